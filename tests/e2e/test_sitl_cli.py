"""``python -m sitl`` command line: help, one-line errors with exit code 2, clean signals."""

from __future__ import annotations

import signal

import pytest
from e2e_util import REPO_ROOT, UdpPeer, start_module

from autopilot.mavlink.hil_codec import encode_actuators, mavlink
from autopilot.model.datatypes import ActuatorCommand
from sitl.__main__ import main
from sitl.truthlog import read_truth_log

SIM_YAML = REPO_ROOT / "params" / "sim.yaml"


def run_cli(*args: str, timeout_s: float = 60.0):
    with start_module("sitl", list(args)) as p:
        rc = p.wait_exit(timeout_s)
        return rc, p.stdout, p.stderr


def assert_one_line_error(rc: int, err: str, fragment: str) -> None:
    assert rc == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert fragment in lines[0]


def test_help_lists_the_options_and_exits_zero():
    rc, out, err = run_cli("--help")
    assert rc == 0 and err == ""
    for opt in ("--autopilot", "--port", "--seed", "--wind", "--speed", "--params", "--sim", "--truth-log",
                "--duration", "--initial", "--on-reconnect", "--noiseless"):
        assert opt in out


def test_a_bad_argument_is_one_line_and_exit_two_as_a_process():
    rc, out, err = run_cli("--speed", "fast")
    assert_one_line_error(rc, err, "--speed")


def test_a_bad_yaml_is_one_line_and_exit_two_as_a_process(tmp_path):
    bad = tmp_path / "navig8.yaml"
    bad.write_text("mass: {value: [unclosed\n")
    rc, out, err = run_cli("--params", str(bad))
    assert_one_line_error(rc, err, "not valid YAML")


@pytest.mark.parametrize("args,fragment", [
    (["--speed", "0"], "--speed"),
    (["--speed", "nan"], "--speed"),
    (["--autopilot", "localhost"], "--autopilot"),
    (["--autopilot", "127.0.0.1:99999"], "--autopilot"),
    (["--port", "-1"], "--port"),
    (["--initial", "hover:1,2"], "--initial"),
    (["--initial", "air"], "--initial"),
    (["--wind", "tornado"], "--wind"),
    (["--seed", "x"], "--seed"),
    (["--on-reconnect", "maybe"], "--on-reconnect"),
    (["--duration", "-1"], "--duration"),
    (["--bogus"], "unrecognized"),
])
def test_bad_arguments_exit_two_with_one_line(capsys, args, fragment):
    with pytest.raises(SystemExit) as exc:
        main(args)
    err = capsys.readouterr().err
    assert_one_line_error(exc.value.code, err, fragment)


def _sim_with(tmp_path, old: str, new: str):
    text = SIM_YAML.read_text()
    assert old in text
    path = tmp_path / "sim.yaml"
    path.write_text(text.replace(old, new))
    return str(path)


@pytest.mark.parametrize("edit,fragment", [
    (("resend_timeout_s: {value: 0.5", "resend_timeout_s: {value: -1"), "resend_timeout_s"),
    (("autopilot_timeout_s: {value: 10.0", "autopilot_timout_s: {value: 10.0"), "link"),
    (("link:", "link: [1, 2]\nlink_old:"), "link"),
])
def test_bad_sim_yaml_exits_two_with_one_line(tmp_path, capsys, edit, fragment):
    rc = main(["--sim", _sim_with(tmp_path, *edit)])
    assert_one_line_error(rc, capsys.readouterr().err, fragment)


def test_an_unresolvable_autopilot_host_exits_two_with_one_line(capsys):
    rc = main(["--autopilot", "no-such-host.invalid:4560"])
    assert_one_line_error(rc, capsys.readouterr().err, "cannot resolve")


def test_missing_files_exit_two_with_one_line(tmp_path, capsys):
    rc = main(["--sim", str(tmp_path / "nope.yaml")])
    assert_one_line_error(rc, capsys.readouterr().err, "no such file")
    assert_one_line_error(main(["--params", str(tmp_path / "nope.yaml")]), capsys.readouterr().err,
                          "no such file")


@pytest.mark.parametrize("which,old,new,fragment", [
    ("params", "mass:            {value: 5.0", "mass:            {value: -5.0", "mass"),
    ("params", "tail_reversible: {value: true", "tail_reversible: {value: maybe", "tail_reversible"),
    ("sim", "physics:", "physics: {rate_hz: [", "not valid YAML"),
    ("sim", "rate_hz:        {value: 1000,", "rate_hz:        {value: 500,", "at least 1000"),
])
def test_bad_values_in_either_yaml_exit_two_with_one_line(tmp_path, capsys, which, old, new, fragment):
    src = REPO_ROOT / "params" / ("navig8.yaml" if which == "params" else "sim.yaml")
    text = src.read_text()
    assert old in text
    path = tmp_path / src.name
    path.write_text(text.replace(old, new, 1))
    assert_one_line_error(main([f"--{which}", str(path)]), capsys.readouterr().err, fragment)


def test_it_prints_where_it_listens_and_where_it_sends_and_does_so():
    with UdpPeer() as peer, start_module("sitl", ["--autopilot", f"127.0.0.1:{peer.port}"]) as proc:
        m = proc.wait_for_line(r"listening on (\S+):(\d+), sending to (\S+):(\d+)")
        listen_port, send_host, send_port = int(m.group(2)), m.group(3), int(m.group(4))
        assert (send_host, send_port) == ("127.0.0.1", peer.port)
        _, addr = peer.wait_for("HEARTBEAT", timeout_s=10)   # it sends there, from where it listens
        assert addr[1] == listen_port
        proc.signal(signal.SIGTERM)
        assert proc.wait_exit(5) == 0


def test_sigterm_stops_cleanly_and_closes_the_truth_log(tmp_path):
    log = tmp_path / "truth.csv"
    with UdpPeer() as peer, start_module("sitl", ["--autopilot", f"127.0.0.1:{peer.port}",
                                                  "--truth-log", str(log)]) as proc:
        port = int(proc.wait_for_line(r"listening on \S+:(\d+)").group(1))
        peer.wait_for("HEARTBEAT", timeout_s=10)
        peer.send(mavlink.MAVLink_heartbeat_message(15, 0, 0, 0, 4, 3), ("127.0.0.1", port))
        for _ in range(20):
            msg, addr = peer.wait_for("HIL_SENSOR", timeout_s=5)
            peer.send(encode_actuators(ActuatorCommand(msg.time_usec, 0, 0, 0, 0, 0, False)), addr)
        proc.signal(signal.SIGTERM)
        assert proc.wait_exit(5) == 0
        proc.wait_for_line(r"stopped at t = ")
        assert "Traceback" not in proc.stderr
    tr = read_truth_log(log)
    assert len(tr) >= 20 and tr.time_s[0] == 0.0

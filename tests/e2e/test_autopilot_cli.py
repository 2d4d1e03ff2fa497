"""The ``python -m autopilot`` command line: help, refusals, several vehicles side by side.

Bad arguments and bad YAML files end with exit code 2 and one line on stderr, never a
traceback. The refusal cases run as concurrent processes (each costs an interpreter start).
Every process is bound to free ports (port 0) or none, so parallel runs never clash.
"""

from __future__ import annotations

import pytest
from e2e_util import AutopilotSitl, start_module

from gcs_scripts.client.vehicle import mavlink

pytestmark = pytest.mark.e2e

#: Options that keep a refused run off every fixed port.
NO_PORTS = ["--sim-port", "0", "--gcs", "none", "--api", "none", "--gcs-bind", "0", "--api-bind", "0"]
EXIT_TIMEOUT_S = 60.0


def run_all(cases: dict[str, list[str]]) -> dict[str, tuple[int, str, str]]:
    """Start every case at once; (exit code, stdout, stderr) of each, all processes stopped."""
    procs = {name: start_module("autopilot", args) for name, args in cases.items()}
    try:
        return {name: (p.wait_exit(EXIT_TIMEOUT_S), p.stdout, p.stderr) for name, p in procs.items()}
    finally:
        for p in procs.values():
            p.stop()


def assert_one_line_refusal(name: str, rc: int, out: str, err: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, f"{name}: exit code {rc}; stderr: {err}"
    assert "Traceback" not in err + out, f"{name}: traceback\n{err}"
    assert len(lines) == 1, f"{name}: {len(lines)} lines on stderr:\n{err}"
    assert lines[0].startswith("navig8-autopilot: error:"), f"{name}: {lines[0]}"
    assert "ready" not in out


def test_help_names_every_option_and_exits_0():
    (rc, out, err), = run_all({"help": ["--help"]}).values()
    assert rc == 0, err
    for opt in ("--sim-port", "--gcs", "--gcs-bind", "--api", "--api-bind", "--sysid", "--instance",
                "--params", "--feedback", "--speed", "--sim-timeout", "--signing-key", "--help"):
        assert opt in out, f"{opt} missing from --help"


def test_bad_arguments_exit_2_with_a_one_line_message(tmp_path):
    params = tmp_path / "autopilot.yaml"
    params.write_text("{}\n")
    p = ["--params", str(params)]
    cases = {
        "unknown option": ["--frobnicate", *p],
        "sysid 0": ["--sysid", "0", *NO_PORTS, *p],
        "sysid 256": ["--sysid", "256", *NO_PORTS, *p],
        "feedback": ["--feedback", "gps", *NO_PORTS, *p],
        "speed word": ["--speed", "fast", *NO_PORTS, *p],
        "speed negative": ["--speed", "-2", *NO_PORTS, *p],
        "port range": [*NO_PORTS, "--sim-port", "70000", *p],
        "port not a number": ["--sim-port", "x", *p],
        "gcs address": [*NO_PORTS, "--gcs", "nohostport", *p],
        "instance": ["--instance", "-1", *NO_PORTS, *p],
    }
    for name, (rc, out, err) in run_all(cases).items():
        assert_one_line_refusal(name, rc, out, err)
    assert params.read_text() == "{}\n"


def test_a_params_file_that_is_not_a_mapping_exits_2_with_a_one_line_message_and_is_left_untouched(tmp_path):
    files = {
        "not yaml": "MPC_LAND_SPEED: [1, 2\n",
        "not a mapping": "- 1\n- 2\n",
    }
    cases = {}
    for i, (name, text) in enumerate(files.items()):
        path = tmp_path / f"values{i}.yaml"
        path.write_text(text)
        cases[name] = ["--params", str(path), *NO_PORTS]
    cases["missing airframe"] = ["--airframe", str(tmp_path / "none.yaml"), *NO_PORTS,
                                 "--params", str(tmp_path / "values0.yaml")]
    for name, (rc, out, err) in run_all(cases).items():
        assert_one_line_refusal(name, rc, out, err)
    for i, text in enumerate(files.values()):
        assert (tmp_path / f"values{i}.yaml").read_text() == text


def test_a_bad_entry_in_the_params_file_never_makes_the_autopilot_unbootable(tmp_path):
    """Each refused entry is one warning naming the file and the parameter; its default is used,
    the rest of the file applies and the file is left as it was (hostile-input rules, design.md
    §6.3). NI_FILT_HZ 60 is inside its range but breaks its cross-constraint at a 100 Hz loop."""
    entries = {
        "NO_SUCH_PARAM: 1.0": "unknown parameter 'NO_SUCH_PARAM'",
        "MPC_LAND_SPEED: 99.0": "MPC_LAND_SPEED: 99 out of range",
        "MPC_LAND_SPEED: fast": "MPC_LAND_SPEED: not a number",
        "MPC_LAND_SPEED: .nan": "MPC_LAND_SPEED: value must be finite",
        "NI_FILT_HZ: 60.0": "NI_FILT_HZ < 0.5 * LOOP_HZ does not hold",
        "MPC_LAND_SPEED: 1" + "0" * 400: "MPC_LAND_SPEED: value out of any range",  # 1e400 as an integer
    }
    procs = {}
    try:
        for i, entry in enumerate(entries):
            path = tmp_path / f"values{i}.yaml"
            path.write_text(f"MIS_TAKEOFF_ALT: 3.0\n{entry}\n")
            procs[entry] = (path, start_module("autopilot", ["--params", str(path), *NO_PORTS]))
        for entry, why in entries.items():
            path, ap = procs[entry]
            ap.wait_for_line("ready")
            ap.stop()  # stdout and stderr are read by two threads: collect both whole before counting
            warnings = [ln for ln in ap.stderr.splitlines() if "warning:" in ln]
            assert len(warnings) == 1 and str(path) in warnings[0] and why in warnings[0], ap.stderr
            assert "Traceback" not in ap.stderr
            assert path.read_text() == f"MIS_TAKEOFF_ALT: 3.0\n{entry}\n"
    finally:
        for _, ap in procs.values():
            ap.stop()


def test_instance_n_offsets_the_ports_and_sets_sysid_n_plus_1(tmp_path):
    params = tmp_path / "autopilot.yaml"
    params.write_text("{}\n")
    args = ["--instance", "3", "--sim-port", "0", "--gcs-bind", "0", "--api-bind", "0",
            "--params", str(params)]
    with start_module("autopilot", args) as ap:
        ap.wait_for_line("ready")
        assert "sysid 4" in ap.stdout
        ap.wait_for_line(r"GCS link: .*-> \('127\.0\.0\.1', 14553\)")
        ap.wait_for_line(r"API link: .*-> \('127\.0\.0\.1', 14543\)")


def test_two_vehicles_fly_side_by_side_with_distinct_sysids_and_ports(tmp_path):
    a = AutopilotSitl(tmp_path / "a.yaml", autopilot_args=["--sysid", "7"])
    b = AutopilotSitl(tmp_path / "b.yaml", autopilot_args=["--sysid", "8"])
    try:
        for pair in (a, b):  # all four processes start together
            pair.start_autopilot(wait=False)
            pair.start_plant(wait=False)
        for pair in (a, b):
            pair.autopilot.wait_for_line("ready")
            pair.sitl.wait_for_line("stepping")
        va, vb = a.connect(), b.connect()
        assert (va.target_system, vb.target_system) == (7, 8)
        # generous vehicle-time budgets: a connection not pumped meanwhile first reads its backlog
        vb.set_param("MPC_TKO_SPEED", 2.0, timeout_s=60)
        assert va.get_param("MPC_TKO_SPEED", timeout_s=60) == pytest.approx(1.0)
        va.arm()
        va.takeoff(1.5)
        va.wait_altitude(1.4, 1.6, hold_s=1.0, timeout_s=20)
        hb = vb.wait_message("HEARTBEAT")
        assert hb.get_srcSystem() == 8 and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert abs(vb.wait_message("LOCAL_POSITION_NED").z) < 0.1  # b is still on the ground
        va.land()
        va.wait_landed(timeout_s=30)
        va.wait_disarmed(timeout_s=10)
        va.close()
        vb.close()
    finally:
        a.stop()
        b.stop()

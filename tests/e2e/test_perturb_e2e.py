"""Plant-only perturbations through the commands (design.md §3.7) and the flight JSON's ``plant`` and
``outcome`` (design.md §7.1): ``navig8 fly`` in process and over UDP, ``python -m sitl``."""

from __future__ import annotations

import json

import pytest

from gcs_scripts import navig8
from gcs_scripts.flight import session
from gcs_scripts.flight.launch import SitlPair
from sitl.__main__ import main as sitl_main


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_navig8_fly_in_process_with_a_heavier_plant_writes_plant_and_outcome(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = navig8.main(["fly", "hover", "--in-process", "--wind", "paper", "--duration", "2", "--plant",
                      "mass=x1.2", "--sim", "sensors.fix_latency=0.02", "--json", str(out), "--no-plots"])
    assert rc == 0, capsys.readouterr().err
    res = json.loads(out.read_text())
    assert res["transport"] == "in-process" and res["outcome"] == "ok"
    assert res["plant"] == {"mass": {"factor": 1.2, "result": {"mass": pytest.approx(6.0)}},
                            "sim": {"sensors.fix_latency": 0.02}}
    assert set(res["rmse"]) == set(res["max_abs_error"]) == {"x", "y", "z", "theta", "psi"}
    assert max(res["rmse"].values()) < 0.05


def test_navig8_fly_in_process_records_a_diverged_flight_and_exits_zero(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = navig8.main(["fly", "hover", "--in-process", "--feedback", "truth", "--duration", "5", "--plant",
                      "b=-0.26", "--json", str(out), "--plots", str(tmp_path / "plots"),
                      # the failure detector off, or it fails safe before the tip-over
                      "--set", "FD_FAIL_R=0", "--set", "FD_FAIL_P=0", "--set", "FD_FAIL_POS=0"])
    assert rc == 0
    assert "Traceback" not in capsys.readouterr().err
    res = json.loads(out.read_text())
    assert res["outcome"] == "diverged" and res["outcome_detail"]["diverged"]["reason"]


@pytest.mark.parametrize("argv, fragment", [
    (["fly", "hover", "--in-process", "--plant", "mass=x3"], "no hover trim"),
    (["fly", "hover", "--plant", "mass=x3"], "no hover trim"),        # UDP: before any process starts
    (["fly", "hover", "--in-process", "--plant", "wingspan=x2"], "unknown name 'wingspan'"),
    (["fly", "hover", "--sim", "sensors.nope=1"], "unknown key 'nope'"),
    (["sim", "--plant", "mass=x3"], "no hover trim"),
])
def test_navig8_refuses_a_bad_or_untrimmable_plant_with_one_line_and_exit_two(argv, fragment, capsys):
    assert navig8.main(argv) == 2
    assert fragment in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("argv, fragment", [
    (["--plant", "mass=x3"], "no hover trim"),
    (["--plant", "mass=x3", "--initial", "hover:0,0,5"], "no hover trim"),
    (["--plant", "mass"], "expected NAME=VALUE"),
    (["--sim", "sensors.fix_latency=abc"], "expected a number"),
])
def test_sitl_refuses_a_bad_or_untrimmable_plant_with_one_line_and_exit_two(argv, fragment, capsys):
    assert sitl_main(argv) == 2
    assert fragment in _one_line(capsys.readouterr().err)


def test_navig8_fly_over_udp_perturbs_the_plant_process_only(tmp_path, monkeypatch, capsys):
    pairs: list[SitlPair] = []

    class Spy(SitlPair):
        def __init__(self, **kw):
            super().__init__(**kw)
            pairs.append(self)

    monkeypatch.setattr(session, "SitlPair", Spy)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "udp.json"
    rc = navig8.main(["fly", "hover", "--duration", "2", "--plant", "mass=x1.2", "--plant", "motor_tau=0.045",
                      "--sim", "sensors.fix_latency=0.02", "--json", str(out), "--no-plots"])
    assert rc == 0, capsys.readouterr().err
    (pair,) = pairs
    # the autopilot is started exactly as for a nominal flight: no plant option reaches it
    nominal = SitlPair(wind="none", seed=1, speed="max", feedback="ekf", params_values={}, truth_log=None)
    def unported(a: list[str]) -> list[str]:  # ports, the private params copy and the log directory
        per_pair = ("--sim-port", "--api", "--params", "--log-dir")  # differ per pair
        return [x for i, x in enumerate(a) if x not in per_pair and a[i - 1] not in per_pair]

    nominal.stop()
    assert unported(pair.autopilot_argv) == unported(nominal.autopilot_argv)
    assert all("mass" not in a and "fix_latency" not in a for a in pair.autopilot_argv)
    assert pair.sitl_argv[-6:] == ["--plant", "mass=x1.2", "--plant", "motor_tau=0.045",
                                   "--sim", "sensors.fix_latency=0.02"]
    assert "sitl: plant perturbed" in pair.sitl.tail(200)
    res = json.loads(out.read_text())
    assert res["transport"] == "udp" and res["outcome"] == "ok" and res["outcome_detail"]["failsafes"] == []
    assert res["plant"]["mass"]["result"] == {"mass": pytest.approx(6.0)}
    assert res["plant"]["motor_tau"] == {"value": 0.045, "result": {"motor_tau": 0.045}}
    assert res["plant"]["sim"] == {"sensors.fix_latency": 0.02}
    assert max(res["rmse"].values()) < 0.05

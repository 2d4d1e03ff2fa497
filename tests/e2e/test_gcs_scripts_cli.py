"""Every ground-station script: --help works, and with no vehicle it fails fast and clearly."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from gcs_scripts.flight.processes import free_udp_port
from gcs_scripts.tools.fly import CASE_SCRIPTS

#: every case of tools.fly is a sub-command of its own
CASES = [c.name for c in CASE_SCRIPTS]
SCRIPTS = [
    "fly",
    "mission",
    "params",
    "tune",
    "record",
    "report",
]

#: arguments that make each script try to talk to a vehicle
NEEDS_VEHICLE = {
    **{f"fly {case}": [] for case in CASES},
    "mission": ["MISSION"],
    "params": ["list"],
    "tune": ["NI_LAT_Y_P", "1", "2"],
    "record": ["--csv", "x.csv", "--duration", "1"],
}


def _run(args, cwd, timeout=60):
    return subprocess.run(
        [sys.executable, "-m", *args], capture_output=True, text=True, timeout=timeout, cwd=cwd
    )


def _main(script):
    import importlib

    return importlib.import_module(f"gcs_scripts.tools.{script}").main


def _script_and_args(name: str) -> tuple[str, list[str]]:
    """``"fly hover"`` -> ("fly", ["hover"]): the module and the sub-command."""
    script, *sub = name.split()
    return script, sub


@pytest.mark.parametrize("script", SCRIPTS + [f"fly {case}" for case in CASES])
def test_every_script_has_help(script, capsys):
    script, sub = _script_and_args(script)
    with pytest.raises(SystemExit) as info:
        _main(script)([*sub, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "usage:" in out
    if script not in ("report", "fly") or sub:
        assert "--connect" in out and "--timeout" in out


@pytest.mark.parametrize("script", sorted(NEEDS_VEHICLE))
def test_every_script_exits_nonzero_with_a_clear_message_when_no_vehicle_answers(
    script, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    args = list(NEEDS_VEHICLE[script])
    if script == "mission":
        (tmp_path / "m.yaml").write_text("items:\n  - {cmd: takeoff, alt: 3}\n  - {cmd: land}\n")
        args = ["m.yaml"]
    port = free_udp_port()
    t0 = time.monotonic()
    script, sub = _script_and_args(script)
    code = _main(script)([*sub, "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "0.5", *args])
    assert time.monotonic() - t0 < 5
    assert code == 1
    assert "no vehicle" in capsys.readouterr().err


def test_a_script_process_without_a_vehicle_exits_1_without_a_traceback(tmp_path):
    port = free_udp_port()
    r = _run(["gcs_scripts.tools.fly", "paper", "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "1"],
             tmp_path)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "no vehicle" in r.stderr and "Traceback" not in r.stderr


def test_bad_usage_exits_2():
    with pytest.raises(SystemExit) as info:
        _main("params")(["frobnicate"])
    assert info.value.code == 2


def test_report_without_a_file_fails_clearly(tmp_path, capsys):
    assert _main("report")([str(tmp_path / "missing.tlog")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_in_process_main_functions_are_importable():
    import importlib

    for script in SCRIPTS:
        mod = importlib.import_module(f"gcs_scripts.tools.{script}")
        assert callable(mod.main) and (script == "fly" or callable(mod.run))


def test_every_trajectory_case_has_a_fly_sub_command_with_its_own_options(capsys):
    from autopilot.navigation.trajectory import CASES as TRAJECTORY_CASES

    assert tuple(CASES) == TRAJECTORY_CASES
    own = {"sidestep": "--distance", "climb-descent": "--distance", "pitch-hover": "--theta"}
    for case, flag in own.items():
        with pytest.raises(SystemExit):
            _main("fly")([case, "--help"])
        assert flag in capsys.readouterr().out

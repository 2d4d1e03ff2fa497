"""The project skeleton: the packaging metadata, the README test command that ``.ci/run`` must
run verbatim, and the airframe constants' provenance (the import rules between the packages
are tests/unit/test_layering.py, from the import graph)."""

from __future__ import annotations

import re
import tomllib

from e2e_util import REPO_ROOT

PYPROJECT = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())


def test_pyproject_has_the_runtime_stack_a_test_extra_and_the_console_scripts():
    project = PYPROJECT["project"]
    assert project["requires-python"] == ">=3.11"
    names = {re.split(r"[<>=!~ \[]", d, maxsplit=1)[0].lower() for d in project["dependencies"]}
    assert {"pymavlink", "numpy", "scipy", "filterpy", "pyyaml"} <= names
    test_extra = {re.split(r"[<>=!~ \[]", d, maxsplit=1)[0].lower()
                  for d in project["optional-dependencies"]["test"]}
    assert "pytest" in test_extra
    scripts = project["scripts"]
    assert scripts["navig8-sitl"] == "sitl.__main__:main"
    assert scripts["navig8-autopilot"] == "autopilot.__main__:main"
    for pkg in ("autopilot", "sitl", "gcs_scripts", "params", "tests"):
        assert (REPO_ROOT / pkg).is_dir(), pkg


def _readme_test_command() -> str:
    text = (REPO_ROOT / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", text, re.S)
    assert block is not None and block.start() < 400, "the README opens with its install-and-test block"
    lines = [ln for ln in block.group(1).splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    test_lines = [ln for ln in lines if "pytest" in ln]
    assert len(test_lines) == 1, lines
    return test_lines[0]


def test_ci_runs_exactly_the_readme_test_command_in_a_fresh_venv():
    cmd = _readme_test_command()
    assert "pip install -e '.[test]'" in cmd
    pytest_cmd = cmd.split("&&")[-1].strip()
    assert pytest_cmd.startswith("python -m pytest")
    ci = (REPO_ROOT / ".ci" / "run").read_text()
    ci_lines = [ln.strip() for ln in ci.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert ci_lines[-1] == pytest_cmd                     # the last thing CI does is the README's command
    assert any(ln.startswith("python3 -m venv") for ln in ci_lines)
    assert "python -m pip install -q -e '.[test]'" in ci_lines
    assert ci_lines.index("python -m pip install -q -e '.[test]'") < len(ci_lines) - 1


def test_every_airframe_constant_has_a_value_a_unit_and_a_source_note():
    # every constant comes from params/navig8.yaml, with a unit and a source note
    import yaml

    raw = yaml.safe_load((REPO_ROOT / "params" / "navig8.yaml").read_text())
    assert len(raw) >= 28
    for name, entry in raw.items():
        assert set(entry) == {"value", "unit", "source"}, name
        assert str(entry["unit"]).strip() and str(entry["source"]).strip(), name
        src = entry["source"]
        assert src.startswith(("Table 3", "design.md §3.1", "design.md §3.8")), (name, src)
    sim = yaml.safe_load((REPO_ROOT / "params" / "sim.yaml").read_text())
    for section, entries in sim.items():
        for key, entry in entries.items():
            assert {"value", "unit", "description"} <= set(entry), f"{section}.{key}"

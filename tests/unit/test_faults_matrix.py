"""The README's unit x type failure matrix is built from docs/faults.md's table (bench/faults_table.py)."""
# ruff: noqa: E501  (the fixture is table rows as docs/faults.md has them, one per line)

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("faults_table", ROOT / "bench" / "faults_table.py")
ft = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ft)

TABLE = """| failure (at 60 s) | detected after | action | outcome | touchdown | x | y | z | θ | ψ |
|---|---|---|---|---|---|---|---|---|---|
| `nominal` | — | — | ok | — | 1.00 | 1.00 | 1.00 | 1.00 | 1.00 |
| `motor:2=stuck` | 0.08 s | flown on its blade pitch | ok | — | 1.00 | 1.00 | 0.99 | 1.02 | 1.00 |
| `motor:2=off` | 0.05 s | beyond the airframe: failsafe actuator_failure: terminate | failsafe:actuator_failure at 60.0 s | 9.57 m/s, 5°, 1.0 m | 1.55 | 1.08 | 1.07 | 1.18 | 1.22 |
| `servo:1=stuck` | 0.14 s | tilt held; actuator failsafe (COM_ACT_FAIL_ACT) | failsafe:actuator_failure at 60.1 s | 0.59 m/s, 4°, 0.0 m | 1.55 | 1.08 | 1.07 | 1.17 | 1.22 |
| `vio=stuck` | 0.53 s (1 false alarm) | failsafe estimator_failure: land | failsafe:estimator_failure at 61.9 s | 2.73 m/s, 0°, 12.0 m | 3.43 | 1.56 | 3.34 | 1.28 | 1.20 |
| `vio=garbage` | 0.49 s | failsafe geofence: rtl | failsafe:geofence at 60.5 s | — | 1.54 | 1.08 | 1.07 | 1.17 | 1.21 |
| `mag=slow` | — | none | ok | — | 1.01 | 1.01 | 1.00 | 1.12 | 1.07 |
| `motor:1=off, COM_ACT_TERM=0` | 0.06 s | land | failsafe:actuator_failure at 60.1 s | 9.2 m/s, 142°, 0.9 m | 1 | 1 | 1 | 1 | 1 |
| `mag_noise x10` | — | — | ok | — | 1.02 | 1.07 | 1.00 | 1.52 | 3.17 |
"""


def test_each_failure_row_is_one_cell_of_its_unit_and_type():
    lines = ft.matrix(TABLE).splitlines()
    assert lines[0] == "| unit | off | stuck | garbage | wrong | slow | delayed | intermittent |"
    rows = {ln.split("|")[1].strip(): [c.strip() for c in ln.strip("|").split("|")[1:]] for ln in lines[2:]}
    assert list(rows) == ["`motor:2`", "`servo:1`", "`vio`", "`mag`"]      # the nominal, comparison, noise rows left out
    assert rows["`motor:2`"][:2] == ["terminated, 0.05 s, 9.57 m/s", "ok, 0.08 s, ≤1.02×"]
    assert rows["`servo:1`"][1] == "landed, 0.14 s, 0.59 m/s"                 # a failsafe with a touchdown: landed
    assert rows["`vio`"][1:3] == ["landed, 0.53 s, false alarm, 2.73 m/s", "RTL, 0.49 s"]
    assert rows["`mag`"][4] == "ok, —, ≤1.12×"                                # not reported: the worst axis ratio
    assert rows["`mag`"][0] == "·"                                            # a type not flown


def test_the_readme_matrix_is_the_docs_table_s():
    """README.md's matrix is what bench/faults_table.py builds from docs/faults.md now."""
    table = ft._between((ROOT / "docs" / "faults.md").read_text(), ft.BEGIN, ft.END)
    shown = ft._between((ROOT / "README.md").read_text(), ft.MATRIX_BEGIN, ft.MATRIX_END)
    assert shown.strip() == ft.matrix(table).strip()

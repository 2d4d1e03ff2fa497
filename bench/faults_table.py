"""The failures table of docs/faults.md: every supported unit x type, and ten times each sensor's noise.

``python bench/faults_table.py [--jobs 2] [--out docs/faults.md]`` flies, in process, the 150 s
paper path in paper wind with EKF feedback and seed 1: the nominal flight, one flight per
supported unit x type pair (:data:`autopilot.model.failures.SUPPORTED`, every instance) with
the failure at t = 60 s, a dead rotor's best-effort landing beside its termination
(:data:`COMPARE`, design.md §5.4), the blade pitches again with ``NI_ALLOC_MODE=1``, where the
allocation moves them (:data:`MODE1`, ratios to the mode-1 nominal), and one per sensor with its
noise ten times the model
(``--sim sensors.X=10x``). Per row: the detection time after the failure, the action, the
outcome, the touchdown (if the vehicle reached the ground: speed, tilt, distance from the
path) and the RMSE per axis as a ratio to the nominal flight's (over the samples flown: a
flight that ended early is scored up to its end). Writes the table between the markers of
``--out``; ``--only LABEL ...`` re-flies those rows and replaces their lines in it. With the
default ``--out`` the README's compact unit x type matrix (:func:`matrix`) is rebuilt from the
whole table too.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from autopilot.model.failures import SUPPORTED, UNITS  # noqa: E402

T_FAULT = 60.0
NOISE = {"gyro_noise": 0.03, "accel_noise": 0.3, "mag_noise": 0.03, "baro_noise": 1.0, "fix_noise": 0.1}
BEGIN, END = "<!-- faults-table:begin -->", "<!-- faults-table:end -->"
#: the README's compact unit x type matrix, built from the table in --out
MATRIX_BEGIN, MATRIX_END = "<!-- faults-matrix:begin -->", "<!-- faults-matrix:end -->"
DOCS = Path(__file__).resolve().parent.parent / "docs" / "faults.md"
README = DOCS.parent.parent / "README.md"
MATRIX_TYPES = ("off", "stuck", "garbage", "wrong", "slow", "delayed", "intermittent")
AXES = ("x", "y", "z", "theta", "psi")


#: the alternative to the default action, for the choice of design.md §5.4: a dead rotor's best-effort
#: landing on what remains (COM_ACT_TERM 0: COM_ACT_FAIL_ACT, land) against the termination
COMPARE = (("motor:1=off", {"COM_ACT_TERM": 0}), ("motor:2=off", {"COM_ACT_TERM": 0}))
#: the blade pitches where the allocation moves them (NI_ALLOC_MODE 1, design.md §4.8): in the default
#: mode 0 they are held at β0, so a pitch stuck there is harmless and unseen (design.md §5.4)
MODE1 = ("nominal", "blade:1=stuck", "blade:2=stuck", "blade:3=stuck", "blade:1=slow", "blade:2=slow",
         "blade:1=delayed", "blade:2=delayed")


def _rows() -> list[tuple]:
    rows = [("nominal", (), (), {})]
    for unit, types in SUPPORTED.items():
        for t in sorted(types):
            for inst in UNITS[unit]:
                label = f"{unit}:{inst}={t}" if len(UNITS[unit]) > 1 else f"{unit}={t}"
                rows.append((label, (f"{label}@{T_FAULT:g}",), (), {}))
    for label, params in COMPARE:
        name = label + ", " + ", ".join(f"{k}={v}" for k, v in params.items())
        rows.append((name, (f"{label}@{T_FAULT:g}",), (), params))
    for label in MODE1:
        spec = () if label == "nominal" else (f"{label}@{T_FAULT:g}",)
        rows.append((f"{label}, NI_ALLOC_MODE=1", spec, (), {"NI_ALLOC_MODE": 1}))
    for key, v in NOISE.items():
        rows.append((f"{key} x10", (), (f"sensors.{key}={v}",), {}))
    return rows


def fly(row) -> dict:
    import numpy as np

    from gcs_scripts.analysis import scoring
    from gcs_scripts.analysis.flight_record import from_inprocess
    from gcs_scripts.flight.inprocess import fly_in_process
    from gcs_scripts.flight.session import _score

    label, faults, sim, params = row
    r = fly_in_process("paper", wind="paper", feedback="ekf", seed=1, faults=faults, sim_overrides=sim,
                       param_overrides=params)
    score = _score(from_inprocess(r))
    f = r.faults[0] if r.faults else None
    return {"label": label, "outcome": r.outcome, "rmse": {k: float(score.rmse[k]) for k in scoring.AXES},
            "end_s": float(r.t[-1]) if len(r.t) else 0.0,
            "detected": None if f is None or f["detected_t_s"] is None else f["detected_t_s"] - T_FAULT,
            "action": "" if f is None else f["action"], "touchdown": r.touchdown,
            "from_path_m": None if r.touchdown is None else float(np.hypot(
                *(np.asarray(r.touchdown["position"][:2]) - r.pos_d[-1][:2]))),
            "false_alarms": sum(1 for x in r.faults if x["t_s"] is None)}


def _nominal_of(label: str) -> str:
    """The nominal row a row's RMSE is a ratio to: the nominal flown with the same NI_ALLOC_MODE
    (the mode-1 nominal's own row: the mode-0 nominal)."""
    if label.endswith("NI_ALLOC_MODE=1") and not label.startswith("nominal"):
        return "nominal, NI_ALLOC_MODE=1"
    return "nominal"


def table(results: list[dict]) -> str:
    noms = {r["label"]: r["rmse"] for r in results if r["label"].startswith("nominal")}
    lines = ["| failure (at 60 s) | detected after | action | outcome | touchdown | x | y | z | θ | ψ |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        nom = noms[_nominal_of(r["label"])]
        det = "—" if r["detected"] is None else f"{r['detected']:.2f} s"
        if r["false_alarms"]:
            det += f" ({r['false_alarms']} false alarm{'s' if r['false_alarms'] > 1 else ''})"
        outcome = r["outcome"] if r["outcome"] == "ok" else f"{r['outcome']} at {r['end_s']:.1f} s"
        t = r["touchdown"]
        td = "—" if t is None else f"{-t['vz_mps']:.2f} m/s, {t['tilt_deg']:.0f}°, {r['from_path_m']:.1f} m"
        ratios = " | ".join(f"{r['rmse'][k] / nom[k]:.2f}" for k in AXES)
        lines.append(f"| `{r['label']}` | {det} | {r['action'] or '—'} | {outcome} | {td} | {ratios} |")
    n = results[0]["rmse"]
    lines.append("")
    lines.append("Touchdown: the vertical speed at the first contact, the tilt there, and the horizontal "
                 "distance from the path's reference when the failsafe acted. RMSE as ratios to the nominal "
                 "flight (" + ", ".join(f"{k} {n[k]:.4g}" for k in AXES)
                 + "; m and rad), over the samples flown; the `NI_ALLOC_MODE=1` rows to the mode-1 nominal "
                 "(its own row, itself as a ratio to the mode-0 nominal).")
    return "\n".join(lines)


def _cell(row: list[str]) -> str:
    """One matrix cell from a table row (label, detected, action, outcome, touchdown, x..ψ):
    what was done, when it was found, and the worst RMSE ratio (``ok``) or the touchdown speed."""
    _, det, action, outcome, touchdown, *ratios = row
    det = det.split(" (")[0]
    found = det
    alarm = ", false alarm" if "false alarm" in row[1] else ""
    if outcome == "ok":
        return f"ok, {found}{alarm}, ≤{max(float(r) for r in ratios):.2f}×"
    act = next((w for w in ("terminate", "disarm", "rtl", "land") if w in action),
               "land" if touchdown != "—" else outcome.split(" at ")[0])
    act = {"rtl": "RTL", "land": "landed", "terminate": "terminated", "disarm": "disarmed"}.get(act, act)
    td = "" if touchdown == "—" else ", " + touchdown.split(",")[0]
    return f"{act}, {found}{alarm}{td}"


def matrix(table_text: str) -> str:
    """The README's unit x type matrix (:data:`MATRIX_TYPES` across, one line per unit instance)
    from the rows of the docs table; the nominal, comparison and noise rows are left out."""
    cells: dict[str, dict[str, str]] = {}
    for ln in table_text.splitlines():
        if not ln.startswith("| `"):
            continue
        row = [c.strip() for c in ln.strip().strip("|").split("|")]
        label = row[0].strip("`")
        if "=" not in label or "," in label:
            continue
        unit, typ = label.split("=")
        cells.setdefault(unit, {})[typ] = _cell(row)
    head = "| unit | " + " | ".join(MATRIX_TYPES) + " |"
    lines = [head, "|---" * (len(MATRIX_TYPES) + 1) + "|"]
    for unit, by_type in cells.items():
        lines.append(f"| `{unit}` | " + " | ".join(by_type.get(t, "·") for t in MATRIX_TYPES) + " |")
    return "\n".join(lines)


def _between(doc: str, begin: str, end: str) -> str:
    """The text of ``doc`` between its markers ``begin`` and ``end``."""
    return doc[doc.index(begin) + len(begin):doc.index(end)]


def _replace_between(path: Path, begin: str, end: str, text: str) -> None:
    doc = path.read_text()
    a, b = doc.index(begin) + len(begin), doc.index(end)
    path.write_text(doc[:a] + "\n" + text + "\n" + doc[b:])


def _write_matrix(readme: Path, table_text: str) -> None:
    _replace_between(readme, MATRIX_BEGIN, MATRIX_END, matrix(table_text))
    print(f"wrote the matrix in {readme}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=DOCS)
    ap.add_argument("--readme", type=Path, default=None,
                    help="where the compact unit x type matrix goes, between its markers (default: "
                         "README.md when --out is the default docs/faults.md, else nowhere)")
    ap.add_argument("--only", nargs="+", metavar="LABEL",
                    help="fly only these rows (and the nominal, for the ratios) and replace their lines "
                         "in the table already in --out")
    ap.add_argument("--matrix-only", action="store_true",
                    help="fly nothing: rebuild the README's matrix from the table already in --out")
    args = ap.parse_args(argv)
    if args.matrix_only:
        _write_matrix(args.readme or README, _between(args.out.read_text(), BEGIN, END))
        return 0
    rows = _rows()
    if args.only:
        unknown = sorted(set(args.only) - {r[0] for r in rows})
        if unknown:
            print(f"faults_table: no row {', '.join(unknown)}", file=sys.stderr)
            return 2
        want = set(args.only) | {_nominal_of(label) for label in args.only}
        rows = [rows[0]] + [r for r in rows[1:] if r[0] in want]
    with ProcessPoolExecutor(args.jobs) as ex:
        results = list(ex.map(fly, rows))
    text = table(results)
    print(text)
    if args.only:   # the old table with the re-flown rows' lines replaced
        new = {ln.split("`")[1]: ln for ln in text.splitlines() if ln.startswith("| `")}
        old = _between(args.out.read_text(), BEGIN, END).strip("\n").splitlines()
        have = {ln.split("`")[1] for ln in old if ln.startswith("| `")}
        order = [r[0] for r in _rows()]
        out = []
        for ln in old:   # re-flown rows replaced; rows new to the table inserted in _rows order
            if ln.startswith("| `"):
                label = ln.split("`")[1]
                out.append(new.get(label, ln))
                later = order[order.index(label) + 1:] if label in order else []
                for nxt in later:
                    if nxt in have:
                        break
                    if nxt in new:
                        out.append(new[nxt])
                        have.add(nxt)
            else:
                out.append(ln)
        text = "\n".join(out)
    _replace_between(args.out, BEGIN, END, text)
    print(f"wrote {args.out}")
    readme = args.readme or (README if args.out.resolve() == DOCS.resolve() else None)
    if readme is not None:
        _write_matrix(readme, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

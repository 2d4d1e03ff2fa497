"""Generate the parameter reference from the YAML schema (STYLE habit 6).

``python -m autopilot.params.docs`` rewrites ``docs/parameters.md`` (the parameter reference the
README links to); ``--check`` exits 1 if it is stale (the test suite runs the check).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from autopilot.params.store import SCHEMA_DIR, ParamSpec, load_schema

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "parameters.md"


def _fmt(x: float) -> str:
    return f"{x:g}"


def _row(s: ParamSpec) -> str:
    desc = s.description.replace("\n", " ").replace("|", "\\|")
    if s.values:
        desc += " (" + ", ".join(f"{k}: {v}" for k, v in s.values) + ")"
    if s.check_expr:
        desc += f" Must hold: `{s.check_expr}` (LOOP_HZ: the control loop rate)."
    if s.reboot:
        desc += " Applies after a restart."
    return f"| `{s.name}` | {_fmt(s.default)} | {_fmt(s.min)} … {_fmt(s.max)} | {s.unit} | {desc} |"


def table(schema_dir=SCHEMA_DIR) -> str:
    """The Markdown table of every parameter, grouped, in name order within a group."""
    specs = load_schema(schema_dir)
    groups: dict[str, list[ParamSpec]] = {}
    for s in specs.values():
        groups.setdefault(s.group, []).append(s)
    lines = [f"{len(specs)} parameters, generated from `params/schema/*.yaml` by "
             "`python -m autopilot.params.docs`; do not edit by hand.", ""]
    for g in sorted(groups):
        lines += [f"**{g}**", "", "| name | default | range | unit | description |",
                  "|---|---|---|---|---|"]
        lines += [_row(s) for s in sorted(groups[g], key=lambda s: s.name)]
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def render_doc(tbl: str) -> str:
    return "# Autopilot parameters\n\n" + tbl


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/parameters.md is stale")
    args = ap.parse_args(argv)
    tbl = table()
    doc_new = render_doc(tbl)
    if args.check:
        if not DOC.exists() or DOC.read_text(encoding="utf-8") != doc_new:
            print(f"stale: {DOC.name}; run python -m autopilot.params.docs", file=sys.stderr)
            return 1
        return 0
    DOC.parent.mkdir(exist_ok=True)
    DOC.write_text(doc_new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Parameters over MAVLink: list, get, set, save, load, diff (mavlink.io parameter protocol).

    python -m gcs_scripts.tools.params list
    python -m gcs_scripts.tools.params get NI_NN_GAMMA
    python -m gcs_scripts.tools.params set NI_NN_GAMMA 5
    python -m gcs_scripts.tools.params save my.yaml      # every parameter, a flat NAME: value mapping
    python -m gcs_scripts.tools.params load my.yaml      # set every parameter the file names
    python -m gcs_scripts.tools.params diff params/autopilot.yaml

Files are YAML mappings ``NAME: value`` (the autopilot's ``--params`` format); entries of the
form ``NAME: {value: v, ...}`` are read too. ``diff`` exits 0 whether or not values differ
(``--exit-code`` makes a difference exit 1, as ``git diff --exit-code``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import yaml

from gcs_scripts.cli import EXIT_FAILED, add_connection_args, guarded
from gcs_scripts.client.vehicle import Vehicle, connect

__all__ = ["run", "main", "read_param_file", "write_param_file", "diff_params"]

#: Relative tolerance under which two values are the same (float32 on the wire).
REL_TOL = 1e-6


def read_param_file(path: str | Path) -> dict[str, float]:
    """A YAML parameter file as {NAME: value}."""
    raw = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: expected a mapping of NAME: value")
    out = {}
    for name, val in raw.items():
        if isinstance(val, dict):
            if "value" not in val:
                raise ValueError(f"{path}: {name} has no value")
            val = val["value"]
        if isinstance(val, bool) or not isinstance(val, int | float):
            raise ValueError(f"{path}: {name} is not a number: {val!r}")
        out[str(name)] = float(val)
    return out


def write_param_file(path: str | Path, values: dict[str, float]) -> Path:
    """Write {NAME: value} as YAML (integral values as ints), sorted by name."""
    body = {k: (int(v) if float(v).is_integer() else float(v)) for k, v in sorted(values.items())}
    p = Path(path)
    p.write_text(yaml.safe_dump(body, sort_keys=True, default_flow_style=False))
    return p


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=REL_TOL, abs_tol=1e-9)


def diff_params(vehicle_values: dict[str, float], file_values: dict[str, float]) -> list[str]:
    """Lines describing each difference: changed values, names only on one side."""
    lines = []
    for name in sorted(set(vehicle_values) | set(file_values)):
        if name not in vehicle_values:
            lines.append(f"{name}: not on the vehicle (file {file_values[name]:g})")
        elif name not in file_values:
            continue  # a file need not list every parameter (defaults)
        elif not _same(vehicle_values[name], file_values[name]):
            lines.append(f"{name}: vehicle {vehicle_values[name]:g}, file {file_values[name]:g}")
    return lines


def run(
    command: str,
    *,
    connect_str: str,
    timeout_s: float,
    name: str | None = None,
    value: float | None = None,
    file: str | None = None,
    exit_code: bool = False,
    out=print,
) -> int:
    """Execute one params sub-command; returns the exit code."""
    v: Vehicle = connect(connect_str, timeout_s=timeout_s, progress=None)
    try:
        if command == "list":
            for n, val in sorted(v.fetch_all_params(timeout_s=timeout_s).items()):
                out(f"{n:<16} {val:g}")
        elif command == "get":
            out(f"{name} {v.get_param(name, timeout_s=timeout_s):g}")
        elif command == "set":
            out(f"{name} {v.set_param(name, value, timeout_s=timeout_s):g}")
        elif command == "save":
            values = v.fetch_all_params(timeout_s=timeout_s)
            out(f"saved {len(values)} parameters to {write_param_file(file, values)}")
        elif command == "load":
            wanted = read_param_file(file)
            current = v.fetch_all_params(timeout_s=timeout_s)
            unknown = sorted(set(wanted) - set(current))
            if unknown:
                raise ValueError(f"{file}: not vehicle parameters: {', '.join(unknown)}")
            changed = [n for n in sorted(wanted) if not _same(current[n], wanted[n])]
            for n in changed:
                v.set_param(n, wanted[n], timeout_s=timeout_s)
                out(f"{n} {current[n]:g} -> {wanted[n]:g}")
            out(f"loaded {file}: {len(changed)} changed, {len(wanted) - len(changed)} already equal")
        elif command == "diff":
            lines = diff_params(v.fetch_all_params(timeout_s=timeout_s), read_param_file(file))
            for line in lines:
                out(line)
            if not lines:
                out("no differences")
            return EXIT_FAILED if (lines and exit_code) else 0
        else:
            raise ValueError(f"unknown command {command!r}")
    finally:
        v.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m gcs_scripts.tools.params", description=__doc__.splitlines()[0]
    )
    add_connection_args(p)
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="print every parameter")
    g = sub.add_parser("get", help="print one parameter")
    g.add_argument("name")
    s = sub.add_parser("set", help="set one parameter (prints the value the vehicle stored)")
    s.add_argument("name")
    s.add_argument("value", type=float)
    for cmd, what in (
        ("save", "write every parameter to FILE"),
        ("load", "set the parameters FILE names"),
        ("diff", "compare the vehicle with FILE"),
    ):
        c = sub.add_parser(cmd, help=what)
        c.add_argument("file")
        if cmd == "diff":
            c.add_argument("--exit-code", action="store_true", help="exit 1 when there are differences")
    a = p.parse_args(argv)
    return guarded(
        lambda: run(
            a.command,
            connect_str=a.connect,
            timeout_s=a.timeout,
            name=getattr(a, "name", None),
            value=getattr(a, "value", None),
            file=getattr(a, "file", None),
            exit_code=getattr(a, "exit_code", False),
        ),
        p.prog,
    )


if __name__ == "__main__":
    raise SystemExit(main())

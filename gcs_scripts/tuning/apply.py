"""``navig8 tune --apply``: a chosen front point as a parameter file or onto a running autopilot
(design.md §7.2).

``--apply FILE`` writes a parameter values YAML loadable by ``--params``: the run's base values
file (if any) with the chosen gains over it. ``--apply udp:HOST:PORT`` (any pymavlink
connection string) connects to a running autopilot and sets each gain by PARAM_SET, checking
the PARAM_VALUE echo (:meth:`gcs_scripts.client.protocols` ``set_param``).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from autopilot.model.airframe import load_yaml_file

__all__ = ["pick", "apply_point", "is_connection"]

_CONN_PREFIXES = ("udp:", "udpin:", "udpout:", "tcp:", "tcpin:")


def is_connection(target: str) -> bool:
    return target.startswith(_CONN_PREFIXES)


def pick(points: list[dict], knee: int | None, choice: str) -> dict:
    """The front point ``choice`` names: knee, itae (lowest ITAE), ise (lowest ISE) or an index."""
    if not points:
        raise ValueError("the front is empty: nothing to apply")
    if choice == "knee":
        return points[knee if knee is not None else 0]
    if choice == "itae":
        return min(points, key=lambda p: p["objectives"]["itae"])
    if choice == "ise":
        return min(points, key=lambda p: p["objectives"]["ise"])
    try:
        return points[int(choice)]
    except (ValueError, IndexError):
        raise ValueError(f"--pick expects knee, itae, ise or an index < {len(points)}, "
                         f"got {choice!r}") from None


def apply_point(point: dict, target: str, base_params: str | None, timeout_s: float = 10.0,
                progress=print) -> None:
    """Write ``point``'s gains to a values file, or set them on a running autopilot."""
    gains = {k: float(v) for k, v in point["params"].items()}
    if is_connection(target):
        from gcs_scripts.client.vehicle import connect

        v = connect(target, timeout_s=timeout_s, progress=None)
        try:
            for name, value in gains.items():
                echoed = v.set_param(name, value, timeout_s=timeout_s)
                progress(f"PARAM_SET {name} = {value:g}: echoed {echoed:g}")
        finally:
            v.close()
        return
    values = dict(load_yaml_file(Path(base_params))) if base_params else {}
    values.update(gains)
    head = (f"# navig8 tune: front point ITAE {point['objectives']['itae']:.6g} s^2, "
            f"ISE {point['objectives']['ise']:.6g} s (generation {point.get('generation')})"
            + (f" over {base_params}" if base_params else "") + "\n")
    p = Path(target)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(head + yaml.safe_dump(values, sort_keys=False))
    progress(f"wrote {p} ({len(gains)} gains)")

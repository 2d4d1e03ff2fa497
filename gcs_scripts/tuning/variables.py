"""Decision variables of the tuner: named parameters with bounds (design.md §7.2).

The default set is the paper's outer-loop gains of Table 2 (design.md §4.5): the attitude PD
gains of roll, pitch and yaw and the position PID gains of x, y and z, with the y row taken from
the lateral law the loaded parameters fly (``NI_LAT_LAW`` 0: the NDI gains ``NI_LAT_Y_P/D``,
Table 2's; 1: the INDI gains ``NI_LAT_INDI_P/D``; Table 2's y row has no I term, and the
attitude rows no I). Default bounds of a default variable: ×0.5 … ×2 of its Table 2 value,
within the schema range. ``--var NAME`` alone tunes NAME over its whole schema range;
``--var NAME=LO:HI`` over [LO, HI] (checked against the schema).
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.params.store import ParamStore

__all__ = ["Variable", "TABLE2", "default_names", "parse_variables", "DEFAULT_SPAN"]

#: Paper Table 2 (design.md §4.5): the outer-loop gains, published values (not tunables).
TABLE2: dict[str, float] = {
    "NI_ATT_R_P": 2.9, "NI_ATT_R_D": 16.0,
    "NI_ATT_P_P": 2.0, "NI_ATT_P_D": 13.3,
    "NI_ATT_Y_P": 4.8, "NI_ATT_Y_D": 16.0,
    "NI_POS_X_P": 3.1, "NI_POS_X_I": 0.1, "NI_POS_X_D": 2.7,
    "NI_LAT_Y_P": 0.9, "NI_LAT_Y_D": 1.4,
    "NI_POS_Z_P": 5.3, "NI_POS_Z_I": 1.0, "NI_POS_Z_D": 2.9,
}

#: Default bounds of a default variable, as factors of its Table 2 value (the INDI lateral gains,
#: which Table 2 does not have: of their current value).
DEFAULT_SPAN = (0.5, 2.0)


@dataclass(frozen=True)
class Variable:
    """One decision variable: parameter ``name`` in [``lo``, ``hi``]."""

    name: str
    lo: float
    hi: float


def default_names(store: ParamStore) -> list[str]:
    """Table 2's outer-loop gains, the y row of the lateral law ``store`` flies."""
    names = [n for n in TABLE2 if not n.startswith("NI_LAT_")]
    if int(store.get("NI_LAT_LAW")) == 1:
        lat = ["NI_LAT_INDI_P", "NI_LAT_INDI_D"]
    else:
        lat = ["NI_LAT_Y_P", "NI_LAT_Y_D"]
    return names[:9] + lat + names[9:]


def _schema_range(store: ParamStore, name: str) -> tuple[float, float]:
    if name not in store.specs:
        raise ValueError(f"unknown parameter {name!r}")
    spec = store.specs[name]
    return float(spec.min), float(spec.max)


def parse_variables(specs: list[str], store: ParamStore) -> list[Variable]:
    """The variables of ``--var`` items (NAME or NAME=LO:HI); none given: the default set."""
    out: list[Variable] = []
    if not specs:
        for name in default_names(store):
            lo_s, hi_s = _schema_range(store, name)
            ref = TABLE2.get(name, float(store.get(name)))
            out.append(Variable(name, max(lo_s, DEFAULT_SPAN[0] * ref), min(hi_s, DEFAULT_SPAN[1] * ref)))
        return out
    for item in specs:
        name, sep, rng = item.partition("=")
        name = name.strip()
        lo_s, hi_s = _schema_range(store, name)
        if not sep:
            out.append(Variable(name, lo_s, hi_s))
            continue
        lo_t, colon, hi_t = rng.partition(":")
        try:
            lo, hi = float(lo_t), float(hi_t)
        except ValueError:
            raise ValueError(f"--var expects NAME or NAME=LO:HI, got {item!r}") from None
        if not colon or not lo < hi:
            raise ValueError(f"--var {item!r}: need LO < HI")
        if lo < lo_s or hi > hi_s:
            raise ValueError(f"--var {item!r}: outside the schema range [{lo_s:g}, {hi_s:g}]")
        out.append(Variable(name, lo, hi))
    names = [v.name for v in out]
    if len(set(names)) != len(names):
        raise ValueError(f"a variable is named twice: {names}")
    return out

"""Plant-only perturbations: change the plant's truth model, never the autopilot's (design.md §3.7).

Two kinds of change, both applied to the plant process (or the in-process loop's plant) only:

* airframe changes, ``NAME=VALUE`` or ``NAME=xFACTOR`` (``--plant``, and the ``plant.changes``
  list of params/sim.yaml): NAME is a numeric field of :class:`autopilot.model.airframe.Airframe`
  or a group, ``C_T`` (every rotor thrust coefficient: ``C_T_main``, ``C_T_tail``) or ``inertia``
  (every inertia component, ``Ixx Iyy Izz Ixz``: one factor keeps the tensor symmetric and
  positive definite; a group takes only a factor). VALUE is in the unit of params/navig8.yaml
  (degrees for ``dihedral`` and ``tilt_max``); FACTOR multiplies the nominal value.
  :func:`parse_plant_spec` parses one, :func:`apply_plant_changes` returns the changed airframe
  (a new object), :func:`describe` the JSON-able record of what was applied.
* simulation settings, ``section.key=value`` (``--sim``): :func:`apply_sim_overrides` sets a key
  of the loaded sim config, typed like the YAML value it replaces.

Every malformed or unphysical change is a one-line :class:`ValueError` naming the problem.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace

import numpy as np
import yaml

from autopilot.model.airframe import BLADE_POSITIVE, Airframe, ConfigError
from sitl.trim import Trim, TrimError

__all__ = ["PlantChange", "PlantSetup", "parse_plant_spec", "apply_plant_changes", "describe",
           "apply_sim_overrides", "plant_changes_from_sim", "plant_setup", "hover_trim_or_explain",
           "AIRFRAME_FIELDS", "GROUPS"]

#: The numeric airframe fields a change may name (``tail_reversible`` is a bool, ``source`` text).
AIRFRAME_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Airframe)
                                         if f.name not in ("tail_reversible", "source"))
#: Groups: one change applied to every member.
GROUPS: dict[str, tuple[str, ...]] = {"C_T": ("C_T_main", "C_T_tail"),
                                      "inertia": ("Ixx", "Iyy", "Izz", "Ixz")}
#: Groups that take only a factor (one value for every member would not be a valid tensor).
_FACTOR_ONLY = frozenset({"inertia"})
#: Fields given in degrees in params/navig8.yaml (the Airframe holds radians).
DEG_FIELDS = frozenset({"dihedral", "tilt_max", "stall_aoa", "pitch_min_main", "pitch_max_main",
                        "pitch_min_tail", "pitch_max_tail"})
#: Fields physics needs strictly positive (as Airframe.from_yaml checks).
POSITIVE_FIELDS = frozenset({"mass", "gravity", "air_density", "Ixx", "Iyy", "Izz", "omega_main_max",
                             "omega_tail_max", "tilt_max", "motor_tau", "servo_tau", "servo_rate_max",
                             "C_T_main", "C_T_tail", "A_main", "A_tail", "r_main", "r_tail",
                             *BLADE_POSITIVE})


@dataclass(frozen=True)
class PlantChange:
    """One airframe change: ``name`` (a field or a group), ``factor`` or ``value`` (exactly one)."""

    name: str
    factor: float | None = None
    value: float | None = None  # in the unit of params/navig8.yaml (degrees for angles)

    @property
    def members(self) -> tuple[str, ...]:
        """The airframe fields it changes."""
        return GROUPS.get(self.name, (self.name,))

    @property
    def text(self) -> str:
        """The spec as given on the command line."""
        return f"{self.name}=x{self.factor!r}" if self.factor is not None else f"{self.name}={self.value!r}"


def _names_hint() -> str:
    return f"groups {', '.join(GROUPS)}; fields {', '.join(AIRFRAME_FIELDS)}"


def parse_plant_spec(text: str) -> PlantChange:
    """Parse ``NAME=VALUE`` or ``NAME=xFACTOR`` (module docstring); a bad spec is a ValueError."""
    if not isinstance(text, str):
        raise ValueError(f"plant change must be text NAME=VALUE or NAME=xFACTOR, got {text!r}")
    name, sep, rhs = text.strip().partition("=")
    name, rhs = name.strip(), rhs.strip()
    if not sep or not name or not rhs:
        raise ValueError(f"plant change {text!r}: expected NAME=VALUE or NAME=xFACTOR")
    if name not in GROUPS and name not in AIRFRAME_FIELDS:
        raise ValueError(f"plant change {text!r}: unknown name {name!r} ({_names_hint()})")
    is_factor = rhs[0] in "xX"
    number = rhs[1:].strip() if is_factor else rhs
    try:
        v = float(number)
    except ValueError:
        raise ValueError(f"plant change {text!r}: {number!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"plant change {text!r}: the number must be finite")
    if is_factor:
        if not v > 0:
            raise ValueError(f"plant change {text!r}: a factor must be > 0")
        return PlantChange(name, factor=v)
    if name in _FACTOR_ONLY:
        raise ValueError(f"plant change {text!r}: the group {name!r} takes only a factor (xFACTOR)")
    if name in POSITIVE_FIELDS and not v > 0:
        raise ValueError(f"plant change {text!r}: {name} must be > 0")
    return PlantChange(name, value=v)


def _as_changes(changes) -> list[PlantChange]:
    return [c if isinstance(c, PlantChange) else parse_plant_spec(c) for c in changes]


def apply_plant_changes(airframe: Airframe, changes: Sequence[PlantChange | str]) -> Airframe:
    """The airframe with ``changes`` applied in order (a new object; ``airframe`` is untouched).

    Raises ValueError if a result is non-finite, not positive where physics needs it, the
    inertia tensor is no longer positive definite, or a pitch range leaves no hover trim
    (:meth:`Airframe.check_blades`)."""
    changes = _as_changes(changes)
    if not changes:
        return airframe
    values = {name: getattr(airframe, name) for name in AIRFRAME_FIELDS}
    for ch in changes:
        for m in ch.members:
            if ch.factor is not None:
                values[m] = values[m] * ch.factor
            else:
                values[m] = math.radians(ch.value) if m in DEG_FIELDS else float(ch.value)
            if not math.isfinite(values[m]):
                raise ValueError(f"plant change {ch.text}: {m} becomes {values[m]} (not finite)")
            if m in POSITIVE_FIELDS and not values[m] > 0:
                raise ValueError(f"plant change {ch.text}: {m} must stay > 0, becomes {values[m]:g}")
    note = " ".join(c.text for c in changes)
    out = replace(airframe, **values, source=f"{airframe.source} (plant: {note})")
    if np.any(np.linalg.eigvalsh(out.inertia) <= 0):
        raise ValueError(f"plant changes {note}: the inertia tensor is not positive definite")
    try:
        out.check_blades()
    except ValueError as exc:
        raise ValueError(f"plant changes {note}: {exc}") from None
    return out


def describe(changes: Sequence[PlantChange | str], base: Airframe | None = None,
             sim_overrides: Sequence[str] = ()) -> dict:
    """The JSON-able record of a perturbation: ``{NAME: {"factor": f} or {"value": v}}``, with
    ``"result"`` ({field: SI value} of the perturbed airframe) when ``base`` is given, and
    ``"sim"`` ({section.key: value}) when there are sim overrides. A name given twice keeps the
    last spec (the result is that of every change in order)."""
    changes = _as_changes(changes)
    out: dict = {}
    final = apply_plant_changes(base, changes) if base is not None else None
    for ch in changes:
        entry: dict = {"factor": ch.factor} if ch.factor is not None else {"value": ch.value}
        if final is not None:
            entry["result"] = {m: float(getattr(final, m)) for m in ch.members}
        out[ch.name] = entry
    if sim_overrides:
        out["sim"] = {key: value for key, value in (_split_override(s) for s in sim_overrides)}
    return out


def plant_changes_from_sim(sim: Mapping) -> list[PlantChange]:
    """The ``plant.changes`` list of a loaded sim config (empty if absent), parsed."""
    specs = sim.get("plant", {}).get("changes", []) or []
    if isinstance(specs, str) or not isinstance(specs, (list, tuple)):
        raise ValueError(f"sim config plant.changes must be a list of NAME=VALUE / NAME=xFACTOR, "
                         f"got {specs!r}")
    return [parse_plant_spec(s) for s in specs]


# --- simulation settings --------------------------------------------------------------------------
def _split_override(text: str) -> tuple[str, object]:
    if not isinstance(text, str):
        raise ValueError(f"sim override must be text section.key=value, got {text!r}")
    key, sep, rhs = text.strip().partition("=")
    key, rhs = key.strip(), rhs.strip()
    section, dot, name = key.partition(".")
    if not sep or not dot or not section or not name or not rhs:
        raise ValueError(f"sim override {text!r}: expected section.key=value")
    try:
        value = yaml.safe_load(rhs)
    except yaml.YAMLError:
        raise ValueError(f"sim override {text!r}: {rhs!r} is not a value") from None
    return key, value


def _number(value, text: str, want_int: bool):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"sim override {text!r}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"sim override {text!r}: the number must be finite")
    if want_int:
        if float(value) != int(value):
            raise ValueError(f"sim override {text!r}: expected an integer, got {value!r}")
        return int(value)
    return float(value)


def _typed_like(old, value, text: str):
    """``value`` checked and converted to the type of ``old`` (the YAML value it replaces)."""
    if isinstance(old, bool):
        if not isinstance(value, bool):
            raise ValueError(f"sim override {text!r}: expected true or false, got {value!r}")
        return value
    if isinstance(old, (int, float)):
        return _number(value, text, want_int=isinstance(old, int))
    if old is None:  # an optional number (null = derived)
        return None if value is None else _number(value, text, want_int=False)
    if isinstance(old, str):
        if not isinstance(value, (str, int, float)) or isinstance(value, bool):
            raise ValueError(f"sim override {text!r}: expected text, got {value!r}")
        return str(value)
    if isinstance(old, list):
        if not isinstance(value, list) or len(value) != len(old):
            raise ValueError(f"sim override {text!r}: expected a list of {len(old)} like {old!r}")
        return [_typed_like(o, v, text) for o, v in zip(old, value, strict=True)]
    raise ValueError(f"sim override {text!r}: cannot override a {type(old).__name__}")


def apply_sim_overrides(sim: dict, specs: Sequence[str]) -> dict:
    """A copy of the loaded sim config (``{section: {key: value}}``) with each ``section.key=value``
    of ``specs`` set, typed like the value it replaces; unknown sections and keys are errors.
    ``plant.changes`` is set through ``--plant``, not here."""
    out = copy.deepcopy(sim)
    for text in specs:
        key, value = _split_override(text)
        section, _, name = key.partition(".")
        if section == "plant":
            raise ValueError(f"sim override {text!r}: plant changes are given with --plant NAME=VALUE")
        if section not in out:
            raise ValueError(f"sim override {text!r}: unknown section {section!r} "
                             f"(sections: {', '.join(sorted(out))})")
        if name not in out[section]:
            raise ValueError(f"sim override {text!r}: unknown key {name!r} in [{section}] "
                             f"(keys: {', '.join(sorted(out[section]))})")
        out[section][name] = _typed_like(out[section][name], value, text)
    return out


# --- the plant's model, from the files and the command line ---------------------------------------
@dataclass(frozen=True)
class PlantSetup:
    """The plant's airframe and sim config after every change, and what was changed."""

    nominal: Airframe
    airframe: Airframe
    sim: dict
    changes: tuple[PlantChange, ...]
    sim_overrides: tuple[str, ...]

    @property
    def perturbed(self) -> bool:
        return bool(self.changes or self.sim_overrides)

    @property
    def note(self) -> str:
        """The changes as command-line text ("" if none)."""
        return " ".join([*(c.text for c in self.changes), *self.sim_overrides])

    def description(self) -> dict:
        """:func:`describe` of this setup (the flight JSON's ``plant``)."""
        return describe(self.changes, self.nominal, self.sim_overrides)


def plant_setup(airframe: Airframe, sim: dict, plant: Sequence[str] = (),
                sim_overrides: Sequence[str] = ()) -> PlantSetup:
    """Apply the sim file's ``plant.changes``, then ``plant`` (``--plant``), to ``airframe``, and
    ``sim_overrides`` (``--sim``) to a copy of ``sim``. Inputs untouched; any bad spec is a
    one-line :class:`ConfigError` (exit code 2 in every process shell)."""
    if isinstance(plant, str) or isinstance(sim_overrides, str):
        raise ConfigError("plant and sim_overrides must be sequences of specs, not one string")
    try:
        changes = (*plant_changes_from_sim(sim), *(parse_plant_spec(p) for p in plant))
        new_sim = apply_sim_overrides(sim, sim_overrides)
        new_af = apply_plant_changes(airframe, changes)
    except ConfigError:
        raise
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return PlantSetup(airframe, new_af, new_sim, tuple(changes), tuple(sim_overrides))


def hover_trim_or_explain(plant, setup: PlantSetup, theta: float = 0.0, psi: float = 0.0) -> Trim:
    """``plant.hover_trim(theta, psi)``; with no trim, a one-line TrimError naming the changes."""
    try:
        return plant.hover_trim(theta, psi)
    except TrimError as exc:
        why = " ".join(str(exc).split())
        if not setup.perturbed:
            raise TrimError(why) from None
        raise TrimError(f"the perturbed plant ({setup.note}) has no hover trim: {why}") from None

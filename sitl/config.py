"""Simulation settings from ``params/sim.yaml`` (DESIGN §3.4-§3.6, §6.1).

The file has sections (``physics``, ``ground``, ``link``, ``sensors``, ``home``, ``wind`` ...),
each a mapping ``key: {value, unit, description}``. :func:`load_sim_config` validates that
shape and returns plain ``{section: {key: value}}``; each module turns its own section into a
frozen dataclass with ``from_section`` (so the keys it needs are checked in one place and an
unknown key is an error there).
"""

from __future__ import annotations

from pathlib import Path

from autopilot.model.airframe import PARAMS_DIR, ConfigError, load_yaml_file

__all__ = ["DEFAULT_SIM_PATH", "load_sim_config", "section_to_kwargs"]

DEFAULT_SIM_PATH = PARAMS_DIR / "sim.yaml"


def load_sim_config(path=DEFAULT_SIM_PATH) -> dict[str, dict]:
    """Read sim.yaml into ``{section: {key: value}}``; malformed entries raise ConfigError."""
    raw = load_yaml_file(path)
    out: dict[str, dict] = {}
    for section, entries in raw.items():
        if not isinstance(entries, dict):
            raise ConfigError(f"{path}: section '{section}' must be a mapping")
        values = {}
        for key, entry in entries.items():
            if not isinstance(entry, dict) or "value" not in entry:
                raise ConfigError(f"{path}: {section}.{key} needs value, unit, description")
            values[key] = entry["value"]
        out[section] = values
    return out


def section_to_kwargs(section: dict, cls, name: str) -> dict:
    """Check a section against a dataclass's fields: every field present, nothing unknown."""
    from dataclasses import MISSING, fields

    wanted = {f.name: f for f in fields(cls)}
    unknown = sorted(set(section) - set(wanted))
    if unknown:
        raise ConfigError(f"sim config [{name}]: unknown keys {unknown}")
    missing = sorted(k for k, f in wanted.items()
                     if k not in section and f.default is MISSING and f.default_factory is MISSING)
    if missing:
        raise ConfigError(f"sim config [{name}]: missing keys {missing}")
    return {k: section[k] for k in wanted if k in section}


def resolve(path) -> Path:
    return Path(path).expanduser().resolve()

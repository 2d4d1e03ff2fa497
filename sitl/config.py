"""Checks of the plant's sections of ``params/sim.yaml`` (design.md §3.4-§3.6, §6.1).

The file is read by :func:`autopilot.model.sim_config.load_sim_config` (shared with the
autopilot process) into ``{section: {key: value}}``; each plant module turns its own section
into a frozen dataclass with ``from_section`` through :func:`section_to_kwargs` (so the keys it
needs are checked in one place and an unknown key is an error there).
"""

from __future__ import annotations

from dataclasses import MISSING, fields
from pathlib import Path

from autopilot.model.airframe import ConfigError

__all__ = ["section_to_kwargs", "resolve"]


def section_to_kwargs(section: dict, cls, name: str) -> dict:
    """Check a section against a dataclass's fields: every field present, nothing unknown."""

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

"""The simulation settings file ``params/sim.yaml`` (design.md §3.4-§3.6, §6.1), read by both processes.

The file has sections (``physics``, ``ground``, ``link``, ``sensors``, ``home``, ``wind`` ...),
each a mapping ``key: {value, unit, description}``. :func:`load_sim_config` validates that
shape and returns plain ``{section: {key: value}}``. The plant turns each section into a frozen
dataclass; the autopilot process reads the home point, the magnetic field and the IMU rate.
"""

from __future__ import annotations

from autopilot.model.airframe import PARAMS_DIR, ConfigError, load_yaml_file

__all__ = ["DEFAULT_SIM_PATH", "load_sim_config"]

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

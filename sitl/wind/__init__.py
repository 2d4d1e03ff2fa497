"""Wind models for the plant: the factory and the public names (design.md §3.5).

Every model is a :class:`~sitl.wind.base.WindModel` (:mod:`sitl.wind.base`: the interface, the
``wind`` settings, the seeding and the physical drag). Models:

``none``
    No wind (:class:`~sitl.wind.base.NoWind`).
``paper``
    The paper's model (§5.2, Eq. 44-47) reproduced as written, oddities included
    (:mod:`sitl.wind.paper`).
``paper-physical``
    The same wind field with physical drag: air-relative velocity, resolved into B
    (:mod:`sitl.wind.paper`).
``dryden``
    Dryden turbulence, MIL-HDBK-1797 low-altitude forms, on a mean wind
    (:mod:`sitl.wind.dryden`).
``gust``
    Discrete 1 - cos gusts on a mean wind (:mod:`sitl.wind.dryden`).

Determinism: every model draws from its own ``numpy.random.Generator(PCG64(...))``,
one child :class:`numpy.random.SeedSequence` per random process, so the same seed gives the
same wind bit for bit. The paper's field (and the gust) as a function of time does not even
depend on the step size: its draws happen at the field's own event times, one generator per
process. Dryden turbulence is white-noise driven, so its realisation depends on dt (its
statistics do not). Time must increase between calls; after a jump back the models carry on
(no replay) and stay within their envelopes.
"""

from __future__ import annotations

import numpy as np

from autopilot.model.airframe import ConfigError
from sitl.wind.base import NoWind, WindModel, WindParams, child_generators, drag_force_B
from sitl.wind.dryden import DiscreteGustWind, DrydenWind
from sitl.wind.paper import PaperPhysicalWind, PaperWind

__all__ = [
    "WIND_MODELS",
    "WindModel",
    "WindParams",
    "NoWind",
    "PaperWind",
    "PaperPhysicalWind",
    "DrydenWind",
    "DiscreteGustWind",
    "make_wind",
    "child_generators",
    "drag_force_B",
]

#: Names accepted by :func:`make_wind`.
WIND_MODELS = ("none", "paper", "paper-physical", "dryden", "gust")


def make_wind(name: str, cfg: dict, seed: int | np.random.SeedSequence) -> WindModel:
    """Build the wind model ``name`` from the ``wind`` section ``cfg`` (plain ``{key: value}``).

    Parameters
    ----------
    name : one of :data:`WIND_MODELS`.
    cfg : ``autopilot.model.sim_config.load_sim_config()['wind']``.
    seed : int or SeedSequence; the same seed gives the same wind bit for bit.

    Raises
    ------
    ConfigError
        Unknown model name or a bad ``wind`` section.
    """
    params = WindParams.from_section(cfg)
    if name == "none":
        return NoWind()
    if name == "paper":
        return PaperWind(params, seed)
    if name == "paper-physical":
        return PaperPhysicalWind(params, seed)
    if name == "dryden":
        return DrydenWind(params, seed)
    if name == "gust":
        return DiscreteGustWind(params, seed)
    raise ConfigError(f"unknown wind model '{name}'; expected one of {', '.join(WIND_MODELS)}")

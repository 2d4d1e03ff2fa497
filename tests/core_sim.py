"""Test helper: a flight core and the plant, both at the hover trim (not a test module).

``core_at_hover()`` builds the nominal airframe's plant (no wind, sensor seed 2) at rest in its
hover trim 5 m up, and a FlightCore (default parameters, not persisted) reset to the same trim
command and actuator state, so a test can step the two in lockstep from there."""

from __future__ import annotations

import numpy as np

from autopilot.core import FlightCore
from autopilot.model import frames
from autopilot.model.airframe import Airframe
from autopilot.model.sim_config import load_sim_config
from autopilot.params.store import ParamStore
from sitl.plant import Plant


def core_at_hover(height_m: float = 5.0) -> tuple[FlightCore, Plant]:
    """(core, plant) at the hover trim (module doc)."""
    af = Airframe.from_yaml()
    sim = load_sim_config()
    plant = Plant.from_sim(af, sim, "none", 2)
    trim = plant.hover_trim()
    plant.reset(plant.hover_trim_state((0.0, 0.0, height_m)))
    mag_W = frames.w_from_ned(np.asarray(sim["sensors"]["mag_field_ned"], dtype=float))
    core = FlightCore(af, ParamStore.load(persist=False), mag_W, 0.01)
    core.reset(trim.command, trim.actuators)
    return core, plant

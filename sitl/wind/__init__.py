"""Wind models for the plant (DESIGN.md §3.5): see :mod:`sitl.wind.base`."""

from sitl.wind.base import (
    WIND_MODELS,
    NoWind,
    WindModel,
    WindParams,
    child_generators,
    drag_force_B,
    make_wind,
)

__all__ = ["WIND_MODELS", "WindModel", "WindParams", "NoWind", "make_wind", "child_generators",
           "drag_force_B"]

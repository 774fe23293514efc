"""Controllers (section 4): open loop, and the heading controller with its rudder allocation and sail trim."""

from __future__ import annotations

import numpy as np

from ..physics.frames import wind_velocity
from .heading import HeadingController
from .open_loop import OpenLoopController

__all__ = ["OpenLoopController", "HeadingController", "make_controller"]


def make_controller(scenario):
    """The controller object for ``scenario.control`` (see :class:`OpenLoopController` for the protocol)."""
    control = scenario.control
    if control.mode == "open_loop":
        return OpenLoopController(control.delta_s, control.delta_r)
    if control.mode == "heading":
        wind = wind_velocity(scenario.wind.speed, scenario.wind.direction)
        current = np.array([*scenario.current.velocity, 0.0])
        return HeadingController(control, scenario.boat, scenario.environment, scenario.model, wind, current)
    raise ValueError(f"unknown control mode {control.mode!r}")

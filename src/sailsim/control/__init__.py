"""Controllers (section 4): open loop, the heading controller with its rudder allocation and sail trim,
and the mission guidance above it."""

from __future__ import annotations

from ..models import get_model
from .guidance import Guidance
from .heading import HeadingController
from .open_loop import OpenLoopController
from .reference import TimedReference

__all__ = ["OpenLoopController", "HeadingController", "Guidance", "TimedReference", "make_controller"]


def make_controller(scenario, wind, current):
    """The controller object for ``scenario.control`` (see :class:`OpenLoopController` for the protocol);
    with a ``scenario.mission`` the :class:`Guidance` sets the heading controller's reference.
    ``wind``, ``current``: functions of ``t`` (s) giving inertial ``(3,)`` velocities (m/s)."""
    control = scenario.control
    if control.mode == "open_loop":
        return OpenLoopController(control.delta_s, control.delta_r)
    if control.mode == "heading":
        if scenario.mission is None:
            reference = TimedReference(control.reference)
        else:
            reference = Guidance(scenario.mission, get_model(scenario.model).kinematics)
        return HeadingController(control, scenario.boat, scenario.environment, scenario.model, wind, current,
                                 reference)
    raise ValueError(f"unknown control mode {control.mode!r}")

"""Controllers (section 4): open loop here; the heading controller and sail trim build on it."""

from __future__ import annotations

from .open_loop import OpenLoopController

__all__ = ["OpenLoopController", "make_controller"]


def make_controller(scenario):
    """The controller object for ``scenario.control`` (see :class:`OpenLoopController` for the protocol)."""
    control = scenario.control
    if control.mode == "open_loop":
        return OpenLoopController(control.delta_s, control.delta_r)
    raise ValueError(f"unknown control mode {control.mode!r}")

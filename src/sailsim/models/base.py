"""What the models share: inputs, body kinematics and the assembly of the loads."""

from __future__ import annotations

from typing import NamedTuple

from ..physics import component_loads
from ..physics.frames import to_body, vector

__all__ = ["Inputs", "Kinematics", "loads_on"]


class Inputs(NamedTuple):
    """Sail and rudder angles (rad) and their rates (rad/s; zero for held inputs)."""

    delta_s: object
    delta_r: object
    delta_s_dot: object = 0.0
    delta_r_dot: object = 0.0


class Kinematics(NamedTuple):
    """Orientation ``R`` (body to inertial, a :class:`~sailsim.physics.frames.Vector` of its rows), body
    velocity ``v`` and rate ``omega`` (:class:`~sailsim.physics.frames.Vector` s)."""

    R: object
    v: object
    omega: object


def loads_on(kin: Kinematics, inputs: Inputs, boat, environment, wind, current, exact: bool):
    """The component loads of section 3.1 at the kinematic state ``kin`` (wind, current inertial: Vectors
    or ``(..., 3)`` arrays)."""
    return component_loads(boat, environment, kin.v, kin.omega, to_body(kin.R, vector(wind)),
                           to_body(kin.R, vector(current)), inputs.delta_s, inputs.delta_r,
                           inputs.delta_s_dot, inputs.delta_r_dot, exact)

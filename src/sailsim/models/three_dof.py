"""The 3-DOF control model (17)-(18): surge, sway and yaw, no roll (phi = 0), m33 ~ m22."""

from __future__ import annotations

from ..physics.frames import E3, Vector, rot_z, stack, to_inertial
from ..physics.hull import coriolis
from .base import Inputs, Kinematics, loads_on

STATE_NAMES = ("x", "y", "psi", "u", "v", "r")


def kinematics(state) -> Kinematics:
    """``R = R_psi``, ``v = (V_long, V_lat, 0)``, ``omega = (0, 0, r)``."""
    psi, u, v, r = state[..., 2], state[..., 3], state[..., 4], state[..., 5]
    return Kinematics(rot_z(psi), Vector(u, v, 0.0), Vector(0.0, 0.0, r))


def rhs(state, inputs: Inputs, boat, environment, wind, current, exact: bool = True):
    """``d/dt (x, y, psi, u, v, r)``: (8) for the position, (17) for ``u, v`` and (18) for ``r``."""
    hull = boat.hull
    kin = kinematics(state)
    loads = loads_on(kin, inputs, boat, environment, wind, current, exact)
    # -omega x M v = (m22 r v, -m11 r u, 0): the Coriolis terms of (17)
    mass = Vector(hull.m11, hull.m22, hull.m22)
    coriolis_force, _ = coriolis(mass, mass, kin.v, kin.omega)  # (its torque, unused here, is zero)
    acceleration = (loads.force + coriolis_force) / mass
    position_dot = to_inertial(kin.R, kin.v)
    return stack([position_dot.x, position_dot.y, kin.omega.z, acceleration.x, acceleration.y,
                  loads.torque_about(E3) / hull.J33])


THREE_DOF = ("3dof", STATE_NAMES, rhs, kinematics)

"""The 4-DOF model (14)-(16): surge, sway, roll and yaw, with ``x_3 = theta = 0``.

State ``(x, y, psi, u, v, r, phi, p)``: ``u, v`` are the paper's ``V_long, V_lat`` (velocity of G
in the yawed, un-rolled frame), ``r = omega_3`` and ``p = omega_1`` are body rates (rad/s).
"""

from __future__ import annotations

from ..physics.frames import Vector, matmul, namespace, rot_x, rot_z, stack, to_inertial
from ..physics.hull import coriolis, restoring
from .base import Inputs, Kinematics, loads_on

STATE_NAMES = ("x", "y", "psi", "u", "v", "r", "phi", "p")


def kinematics(state) -> Kinematics:
    """``R = R_psi R_phi``; ``v = (V_long, V_lat cos phi, -V_lat sin phi)`` by (15);
    ``omega = (p, r tan phi, r)`` (section 3.2.2)."""
    xp = namespace(state)
    psi, V_long, V_lat, r, phi, p = (state[..., k] for k in (2, 3, 4, 5, 6, 7))
    c, s = xp.cos(phi), xp.sin(phi)
    return Kinematics(matmul(rot_z(psi), rot_x(phi)), Vector(V_long, V_lat * c, -V_lat * s),
                      Vector(p, r * s / c, r))


def rhs(state, inputs: Inputs, boat, environment, wind, current, exact: bool = True):
    """``d/dt (x, y, psi, u, v, r, phi, p)`` by (14) and (16).

    ``M v_dot = -omega x M v + F`` gives ``V_long_dot = e1^T v_dot`` and
    ``V_lat_dot = e2^T R_phi v_dot`` (16); ``J omega_dot = -omega x J omega + tau + tau_res`` gives
    ``p_dot`` and ``r_dot`` (rows 1 and 3 of (14)); ``phi_dot = p``, ``psi_dot = r / cos phi``.
    ``F_res = 0`` and ``tau_res = -m g l_phi sin(phi) e1`` (section 3.2.2).
    """
    xp = namespace(state)
    hull, six = boat.hull, boat.six_dof
    phi = state[..., 6]
    c, s = xp.cos(phi), xp.sin(phi)
    kin = kinematics(state)
    loads = loads_on(kin, inputs, boat, environment, wind, current, exact)
    mass = Vector(hull.m11, hull.m22, six.m33)
    inertia = Vector(hull.J11, six.J22, hull.J33)
    coriolis_force, coriolis_torque = coriolis(mass, inertia, kin.v, kin.omega)
    weight = hull.m * environment.g
    _, restoring_torque = restoring(kin.R, weight, weight, hull.l_phi, 0.0, phi, 0.0)
    v_dot = (loads.force + coriolis_force) / mass
    omega_dot = (loads.torque + coriolis_torque + restoring_torque) / inertia
    position_dot = to_inertial(kin.R, kin.v)
    return stack([
        position_dot.x, position_dot.y, state[..., 5] / c,
        v_dot.x, c * v_dot.y - s * v_dot.z, omega_dot.z,
        state[..., 7], omega_dot.x,
    ])


FOUR_DOF = ("4dof", STATE_NAMES, rhs, kinematics)

"""The general 6-DOF model (8)-(9) with added mass, in Fossen's form.

State ``(x, y, psi, u, v, r, z, phi, theta, w, p, q)``: position of G (inertial, m), Euler angles
(roll, pitch, yaw; ``R = R_psi R_theta R_phi``), body velocity ``(u, v, w)`` and rate ``(p, q, r)``.
Added mass is diagonal (``A_12 = A_21 = 0``, section 3.2.2), so ``M_T = diag(m11, m22, m33, J11, J22, J33)``
and ``C_T(nu) nu`` is (14)'s ``omega x M v``, ``omega x J omega`` plus the Munk moment ``v x A_11 v``.
"""

from __future__ import annotations

from ..physics.frames import ZERO, Vector, euler_zyx, namespace, stack, to_body, to_inertial, vector
from ..physics.hull import coriolis, munk_moment, resistance, restoring, rotational_damping
from .base import Inputs, Kinematics, loads_on

STATE_NAMES = ("x", "y", "psi", "u", "v", "r", "z", "phi", "theta", "w", "p", "q")


def kinematics(state) -> Kinematics:
    """``R`` from the Euler angles, ``v = (u, v, w)``, ``omega = (p, q, r)``."""
    psi, u, v, r, phi, theta, w, p, q = (state[..., k] for k in (2, 3, 4, 5, 7, 8, 9, 10, 11))
    return Kinematics(euler_zyx(phi, theta, psi), Vector(u, v, w), Vector(p, q, r))


def rhs(state, inputs: Inputs, boat, environment, wind, current, exact: bool = True):
    """``d/dt`` of the 6-DOF state: kinematics (8) with Euler-angle rates, dynamics (9).

    Restoring (3.1.5): buoyancy ``rho_water g max(volume - A_wp z, 0)`` against ``m g``, so heave has
    the hydrostatic stiffness ``rho_water g A_wp``; pitch restores with ``GM_L``, roll with ``l_phi``.
    Heave and pitch get the boat's extra linear damping (``six_dof.heave_damping``, ``pitch_damping``).
    """
    xp = namespace(state)
    hull, six = boat.hull, boat.six_dof
    z, phi, theta = state[..., 6], state[..., 7], state[..., 8]
    kin = kinematics(state)
    loads = loads_on(kin, inputs, boat, environment, wind, current, exact)
    mass = Vector(hull.m11, hull.m22, six.m33)
    inertia = Vector(hull.J11, six.J22, hull.J33)
    coriolis_force, coriolis_torque = coriolis(mass, inertia, kin.v, kin.omega)
    volume = xp.maximum(six.displaced_volume - six.waterplane_area * z, 0.0)
    restoring_force, restoring_torque = restoring(
        kin.R, hull.m * environment.g, environment.rho_water * environment.g * volume,
        hull.l_phi, six.gm_longitudinal, phi, theta)
    heave_force = resistance(kin.v - to_body(kin.R, vector(current)), ZERO,
                             Vector(0.0, 0.0, six.heave_damping))
    pitch_torque = rotational_damping(kin.omega, ZERO, Vector(0.0, six.pitch_damping, 0.0))
    force = loads.force + coriolis_force + restoring_force + heave_force
    torque = (loads.torque + coriolis_torque + munk_moment(mass - Vector(hull.m, hull.m, hull.m), kin.v)
              + restoring_torque + pitch_torque)
    v_dot, omega_dot = force / mass, torque / inertia
    position_dot = to_inertial(kin.R, kin.v)
    p, q, r = kin.omega
    c_phi, s_phi, c_theta, t_theta = xp.cos(phi), xp.sin(phi), xp.cos(theta), xp.tan(theta)
    return stack([
        position_dot.x, position_dot.y, (s_phi * q + c_phi * r) / c_theta,
        v_dot.x, v_dot.y, omega_dot.z,
        position_dot.z, p + (s_phi * q + c_phi * r) * t_theta, c_phi * q - s_phi * r,
        v_dot.z, omega_dot.x, omega_dot.y,
    ])


SIX_DOF = ("6dof", STATE_NAMES, rhs, kinematics)

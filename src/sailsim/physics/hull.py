"""Hull: resistance and rotational damping (3.1.4), hydrostatic restoring (3.1.5), inertial terms (9), (14).

Body-frame vectors are :class:`~sailsim.physics.frames.Vector` s; coefficients are per-axis triples (a
tuple, a Vector, or an ``(N, 3)`` array of one per boat).
"""

from __future__ import annotations

from .frames import Vector, cross, matrix, namespace, vector

__all__ = ["resistance", "rotational_damping", "restoring", "coriolis", "munk_moment"]


def _quadratic_linear(x, quadratic, linear):
    """``-c_q |x_i| x_i - c_l x_i`` per axis, as ``x_i (-c_q |x_i| - c_l)``."""
    x = vector(x)
    return x * (-vector(quadratic) * abs(x) - vector(linear))


def resistance(relative_velocity, quadratic, linear):
    """Hull resistance of 3.1.4, N: ``F_d = -c_1 |v_a.e| (v_a.e) e - c_2 (v_a.e) e`` per body axis.

    The paper writes ``-c_1 (v_a.e)^2 e``; written with ``|v_a.e|`` the term opposes motion in both
    directions, as resistance must.  ``relative_velocity = v - v_c`` in the body frame (m/s).
    """
    return _quadratic_linear(relative_velocity, quadratic, linear)


def rotational_damping(omega, quadratic, linear):
    """Resistance torque of 3.1.4, N m: ``tau_d = -c_3 |w_i| w_i - c_4 w_i`` per body axis (same sign fix)."""
    return _quadratic_linear(omega, quadratic, linear)


def restoring(R, weight, buoyancy, gm_transverse, gm_longitudinal, phi, theta):
    """Restoring force and torque of 3.1.5 in the body frame (N, N m), for the rotation ``R`` (its rows, or
    an ``(..., 3, 3)`` array).

    ``F_res = (F_B - m g) k_0`` with buoyancy ``F_B = rho_water g (displaced volume)``; the torque
    ``F_B x GM`` with the metacentric heights ``GM_T`` (= l_phi) and ``GM_L``:
    ``tau_res = -F_B (GM_T sin(phi) cos(theta), GM_L sin(theta), 0)``, which at ``theta = 0`` and
    ``F_B = m g`` is the 4-DOF ``tau_res = -m g l_phi sin(phi) e_1`` of section 3.2.2.
    """
    xp = namespace(phi, theta)
    up_in_body = matrix(R).z  # k_0 in body coordinates: the third row of R
    force = up_in_body * (buoyancy - weight)
    torque = Vector(-buoyancy * gm_transverse * xp.sin(phi) * xp.cos(theta),
                    -buoyancy * gm_longitudinal * xp.sin(theta), 0.0)
    return force, torque


def coriolis(mass_diag, inertia_diag, v, omega):
    """Rigid-body plus added-mass Coriolis terms on the right of (14): ``(-omega x M v, -omega x J omega)``,
    computed as ``(M v) x omega`` and ``(J omega) x omega``.

    ``mass_diag = (m11, m22, m33)``, ``inertia_diag = (J11, J22, J33)``; with ``omega = (0, 0, r)`` and
    ``v = (u, v, 0)`` the first gives the ``m22 r v`` and ``-m11 r u`` of the 3-DOF model (17).
    """
    v, omega, mass, inertia = vector(v), vector(omega), vector(mass_diag), vector(inertia_diag)
    return cross(mass * v, omega), cross(inertia * omega, omega)


def munk_moment(added_mass_diag, v):
    """The moment ``-v x A_11 v = (A_11 v) x v`` that ``C_A(nu) nu`` of (9) adds to (14), N m.

    (14) leaves it out; with ``A_11 = diag(a11, a22, a33)`` its yaw part is ``-(a22 - a11) u v``.
    """
    v = vector(v)
    return cross(vector(added_mass_diag) * v, v)

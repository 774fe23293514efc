"""Sail, rudder and keel: apparent velocities, lift/drag force and torque (eqs. 1-7, 10-13).

All vectors are body-frame :class:`~sailsim.physics.frames.Vector` s (or ``(..., 3)`` arrays, split into
components on entry); angles in rad, speeds in m/s.  Each foil's lift and
drag coefficients come from its model (``foil.model``, :mod:`sailsim.physics.coefficients`): the paper's
(11) by the closed form of :func:`foil_force`, any other by :func:`model_force`.
"""

from __future__ import annotations

from typing import NamedTuple

from .coefficients import coefficients
from .coefficients.paper import lift_drag_coefficients
from .frames import E1, E2, E3, cross, dot, foil_axes, namespace, norm, vector
from .memo import by_identity

__all__ = [
    "FoilLoad", "lift_drag_coefficients", "angle_of_attack", "full_angle_of_attack", "foil_force",
    "model_force", "sail_geometry", "rudder_geometry", "sail_load", "rudder_load", "keel_load",
]


class FoilLoad(NamedTuple):
    """What a foil kernel returns: its force (N), the lever ``GG`` from G to its centre of effort (m) and
    its apparent velocity (m/s); the torque about G is ``GG x F`` (eqs. 2, 5, 7)."""

    force: object
    lever: object
    apparent_velocity: object

    @property
    def torque(self):
        """``GG x F`` (N m, body frame)."""
        return cross(self.lever, self.force)

    def torque_about(self, axis):
        """The torque's component along the body ``axis`` (a unit :class:`~sailsim.physics.frames.Vector`),
        ``axis . (GG x F) = (axis x GG) . F`` (N m): one component without the other two."""
        return dot(cross(axis, self.lever), self.force)


def angle_of_attack(apparent_velocity, normal):
    """``alpha = atan(-v_a . j / sqrt(|v_a|^2 - (v_a . j)^2))`` (sections 3.1.1-3.1.3), rad."""
    apparent_velocity = vector(apparent_velocity)
    across = dot(apparent_velocity, vector(normal))
    square = dot(apparent_velocity, apparent_velocity)
    xp = namespace(across, square)
    along = xp.sqrt(xp.maximum(square - across**2, 0.0))
    return xp.atan2(-across, along)


def foil_force(lam, c0, c1, apparent_velocity, normal, exact: bool = True):
    """Force of a foil with model (11) (eq. 1, 4 or 6), N.

    With (11), ``C_D - C_L tan(alpha) = c0`` (eq. 10) and ``C_L / cos(alpha) = -2 c1 (v_a . n) / |v_a|``,
    so (1) is exactly ``F = -lam c0 |v_a| v_a - 2 lam c1 |v_a| (v_a . n) n`` with ``n`` the foil's j axis.
    ``exact=False`` gives the simplified force (12), which drops the ``c0`` term and is normal to the foil.
    ``lam = rho S / 2`` (kg/m).
    """
    apparent_velocity, normal = vector(apparent_velocity), vector(normal)
    speed = norm(apparent_velocity)
    force = normal * (-2.0 * (lam * c1) * speed * dot(apparent_velocity, normal))
    if exact:
        force = force - apparent_velocity * (lam * c0 * speed)
    return force


def _flow(apparent_velocity, chord, normal):
    """``(|v_a|^2, v_a . j, along)``: ``along`` the length of the part of ``v_a`` in the foil's plane (the
    paper's ``v_a,1,3``), signed by ``v_a . i`` (negative: the flow comes from the trailing edge)."""
    square = dot(apparent_velocity, apparent_velocity)
    across = dot(apparent_velocity, normal)
    xp = namespace(square, across)
    return square, across, xp.copysign(xp.sqrt(xp.maximum(square - across * across, 0.0)),
                                       dot(apparent_velocity, chord))


def full_angle_of_attack(apparent_velocity, chord, normal):
    """The angle of attack on the full circle, ``alpha = atan2(-v_a . j, +-|v_a,1,3|)`` (rad, ``[-pi, pi]``),
    the sign of ``v_a . i`` on the second argument: the paper's angle (sections 3.1.1-3.1.3) where the flow
    comes from the leading edge, ``+-pi`` minus it where it comes from the trailing edge."""
    _, across, along = _flow(vector(apparent_velocity), vector(chord), vector(normal))
    return namespace(across, along).atan2(-across, along)


def model_force(lam, foil, apparent_velocity, chord, normal, exact: bool = True):
    """Force (1) of a foil with the coefficient model of ``foil`` (N); ``chord``, ``normal``: its i, j axes.

    Model (11) (``foil.model == "paper"``) goes through :func:`foil_force`, unchanged.  Any other model:
    ``F = lam (C_L(alpha) |v_a|^2 e_L - C_D(alpha) |v_a| v_a)`` at the full-circle angle of attack
    (:func:`full_angle_of_attack`), where the lift direction of section 3.1.1 on the full circle is
    ``|v_a|^2 e_L = |v_a| (|v_a|^2 j - (v_a . j) v_a) / (+-|v_a,1,3|)``: perpendicular to ``v_a``, of length
    ``|v_a|``, on the side of ``j`` where the flow comes from the leading edge and of ``-j`` where it comes
    from the trailing edge (``k x v_a`` in the foil's plane; the paper's
    ``e_L = sin(alpha) beta + cos(alpha) j`` where the flow comes from the leading edge; taken as zero where
    ``v_a`` is along ``j``).  So
    ``F = lam |v_a| ((C_L |v_a|^2 / along) j - (C_L (v_a . j) / along + C_D) v_a)``.  The simplified
    force (12) exists only for (11), where (10) holds.
    """
    if foil.model == "paper":
        return foil_force(lam, foil.c0, foil.c1, apparent_velocity, normal, exact)
    if not exact:
        raise ValueError(f"the simplified force (12) holds for model (11) only, not for model {foil.model!r}")
    apparent_velocity, chord, normal = vector(apparent_velocity), vector(chord), vector(normal)
    square, across, along = _flow(apparent_velocity, chord, normal)
    xp = namespace(square, across, along)
    speed = xp.sqrt(square)
    inverse = 1.0 / xp.maximum(speed, 1e-300)
    drag, lift = coefficients(xp.atan2(-across, along), foil, (along * inverse, -across * inverse))
    ratio = lift / (along + (along == 0.0))
    scale = lam * speed
    along_normal, along_flow = scale * ratio * square, scale * (ratio * across + drag)
    return normal * along_normal - apparent_velocity * along_flow


@by_identity(maxsize=2)
def sail_geometry(sail, delta_s):
    """``(i_s, j_s, GG_s)``: the sail's axes at ``delta_s`` (rad) and its lever
    ``GG_s = r_s i - l_s i_s + h_s k`` (m).  Cached by identity: an engine passes the held angle of a step
    to each of its stages."""
    i_s, j_s = foil_axes(delta_s)
    return i_s, j_s, E1 * sail.r - i_s * sail.l + E3 * sail.h


@by_identity(maxsize=2)
def rudder_geometry(rudder, delta_r):
    """``(i_r, j_r, GG_r)``: the rudder's axes at ``delta_r`` (rad) and its lever
    ``GG_r = -r_r i - l_r i_r - h_r k`` (m), cached as :func:`sail_geometry`."""
    i_r, j_r = foil_axes(delta_r)
    return i_r, j_r, -(E1 * rudder.r) - i_r * rudder.l - E3 * rudder.h


def sail_load(sail, rho_air, v, omega, wind_body, delta_s, delta_s_dot, exact: bool = True) -> FoilLoad:
    """Sail force (1) and torque (2).

    ``GG_s = r_s i - l_s i_s + h_s k`` and ``v_as = v - v_w + omega x GG_s - l_s delta_s_dot j_s``
    (section 3.1.1); ``v``, ``omega``, ``wind_body`` are body-frame (m/s, rad/s, m/s).
    """
    i_s, j_s, lever = sail_geometry(sail, delta_s)
    v_as = vector(v) - vector(wind_body) + cross(vector(omega), lever) - j_s * (sail.l * delta_s_dot)
    force = model_force(0.5 * rho_air * sail.area, sail, v_as, i_s, j_s, exact)
    return FoilLoad(force, lever, v_as)


def rudder_load(
    rudder, rho_water, v, omega, current_body, delta_r, delta_r_dot, exact: bool = True
) -> FoilLoad:
    """Rudder force (4) and torque (5).

    ``GG_r = -r_r i - l_r i_r - h_r k`` and ``v_ar = v - v_c + omega x GG_r - l_r delta_r_dot j_r`` (3).
    """
    i_r, j_r, lever = rudder_geometry(rudder, delta_r)
    v_ar = vector(v) - vector(current_body) + cross(vector(omega), lever) - j_r * (rudder.l * delta_r_dot)
    force = model_force(0.5 * rho_water * rudder.area, rudder, v_ar, i_r, j_r, exact)
    return FoilLoad(force, lever, v_ar)


def keel_load(keel, rho_water, v, omega, current_body, exact: bool = True) -> FoilLoad:
    """Keel force (6) and torque (7) with ``GG_k = -h_k k`` (the text's ``GG_r`` in (7) is a typo).

    ``v_ak = v - v_c + omega x GG_k``; the keel's normal is the body ``j`` axis.
    """
    lever = E3 * -keel.h
    v_ak = vector(v) - vector(current_body) + cross(vector(omega), lever)
    force = model_force(0.5 * rho_water * keel.area, keel, v_ak, E1, E2, exact)
    return FoilLoad(force, lever, v_ak)

"""Sail trimming: the optimal sail angle of section 4.2, batch-first.

With the simplified force (12), the sail's longitudinal force is
``F_s,1 = 2 c1 lambda_s |v_as| (-(sin delta_s)^2 v_as,1 + sin delta_s cos delta_s v_as,2)``, stationary at
``delta_s = beta/2 + k pi/2`` (k = 0..3) with ``beta = atan2(v_as,2, v_as,1)``: two maxima (k = 0, 2,
``F_s,1 = c1 lambda_s |v_as| (|v_as,12| - v_as,1) >= 0``) and two minima.  The exact force of (1) with
(11) only adds ``-lambda_s c0 |v_as| v_as``, which does not depend on ``delta_s``: it has the same optimum.
"""

from __future__ import annotations

import math

from ..physics.foils import foil_force
from ..physics.frames import Vector, namespace, vector
from . import allocation

__all__ = ["optimal_sail_angle", "optimal_sail_angle_at"]

#: A candidate replaces the best so far only if its force is larger by this fraction: of two equal
#: maxima (``beta/2`` and ``beta/2 +- pi``) the rule keeps ``beta/2``, the smaller ``|delta_s|``.
_TIE = 1e-9


def optimal_sail_angle(v_as, sail, rho_air, delta_s_max):
    """The sail angle ``delta_s`` (rad) of section 4.2 for the apparent velocity ``v_as`` of the sail:
    :func:`optimal_sail_angle_at` the direction ``beta = atan2(v_as,2, v_as,1)``.

    ``v_as = v - v_w`` (body frame, a :class:`~sailsim.physics.frames.Vector` or ``(..., 3)``, m/s; the
    paper's apparent velocity, the opposite of the apparent wind).
    """
    v_as = vector(v_as)
    return optimal_sail_angle_at(namespace(v_as.x, v_as.y).atan2(v_as.y, v_as.x), sail, rho_air, delta_s_max)


def optimal_sail_angle_at(beta, sail, rho_air, delta_s_max):
    """The sail angle ``delta_s`` (rad) of section 4.2 where the apparent velocity ``v_as`` points along
    ``beta`` (rad, from the bow, positive to port: the apparent wind comes from ``beta``); the rule depends
    on nothing else (the force below scales with ``|v_as|^2``).

    ``sail`` a :class:`sailsim.params.Sail`; ``delta_s_max`` the sail's travel (rad).  Each of the four
    candidates ``beta/2 + k pi/2`` (wrapped to ``[-pi, pi)``) is brought within
    ``[-delta_s_max, delta_s_max]`` (an unrealizable one becomes the nearest limit, so the rule is also the
    constrained optimum when ``delta_s_max < pi/2`` cuts off both maxima) and the one with the largest
    ``F_s,1`` is kept, ``F_s,1`` evaluated by the force kernel :func:`sailsim.physics.foils.foil_force` in
    its simplified form (12), the force the rule maximizes, at ``v_as = (cos beta, sin beta, 0)``.  A
    candidate's normal ``j = (-sin, cos, 0)`` is that of ``beta/2`` turned by ``k`` quarter turns, or the
    limit's.  Sail fields, ``rho_air`` and the travel may be per boat ``(N,)``.  A sail whose coefficient
    model is not (11) is trimmed numerically (:func:`sailsim.control.allocation.sail_angle`).
    """
    xp = namespace(beta)
    if sail.model != "paper":
        return allocation.sail_angle(Vector(xp.cos(beta), xp.sin(beta), 0.0), sail, delta_s_max)
    half = beta / 2.0  # in [-pi/2, pi/2]
    cos_half, sin_half = xp.cos(half), xp.sin(half)
    v_as = Vector(cos_half * cos_half - sin_half * sin_half, 2.0 * sin_half * cos_half, 0.0)
    limit = xp.asarray(delta_s_max, dtype=xp.float64)
    cos_limit, sin_limit = xp.cos(limit), xp.sin(limit)
    lam = 0.5 * rho_air * sail.area
    turned = ((cos_half, sin_half), (-sin_half, cos_half), (-cos_half, -sin_half), (sin_half, -cos_half))
    best_angle = best_force = None
    for k, (cos, sin) in enumerate(turned):
        angle = half + k * (math.pi / 2.0)  # in [-pi/2, 2 pi): wrapped by one turn at most
        angle = xp.where(angle >= math.pi, angle - 2.0 * math.pi, angle)
        clipped = xp.clip(angle, -limit, limit)
        inside = clipped == angle
        sin = xp.where(inside, sin, xp.where(clipped > 0.0, sin_limit, -sin_limit))
        normal = Vector(-sin, xp.where(inside, cos, cos_limit), 0.0)
        force = foil_force(lam, sail.c0, sail.c1, v_as, normal, exact=False).x
        if best_force is None:
            best_angle, best_force = clipped, force
            continue
        better = force > best_force + _TIE * xp.abs(best_force)
        best_angle = xp.where(better, clipped, best_angle)
        best_force = xp.where(better, force, best_force)
    return best_angle

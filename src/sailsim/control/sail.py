"""Sail trimming: the optimal sail angle of section 4.2, batch-first.

With the simplified force (12), the sail's longitudinal force is
``F_s,1 = 2 c1 lambda_s |v_as| (-(sin delta_s)^2 v_as,1 + sin delta_s cos delta_s v_as,2)``, that is
``F_s,1 = c1 lambda_s |v_as| |v_as,12| (cos(2 delta_s - beta) - cos beta)`` with
``beta = atan2(v_as,2, v_as,1)``: stationary at ``delta_s = beta/2 + k pi/2`` (k = 0..3), the paper's four
candidates, two maxima (k = 0, 2, ``F_s,1 = c1 lambda_s |v_as| (|v_as,12| - v_as,1) >= 0``) and two minima.
The exact force of (1) with (11) only adds ``-lambda_s c0 |v_as| v_as``, which does not depend on
``delta_s``: it has the same optimum.

Within the sail's travel ``|delta_s| <= L`` the peak is ``clip(beta/2, -L, L)`` (``beta`` in ``[-pi, pi]``):
where ``|beta/2| <= L`` it is the maximum itself (``cos(2 delta_s - beta) = 1``); where ``beta/2 > L`` (so
``L < pi/2``) ``2 delta_s - beta`` stays within ``(-2 pi, 0)``, where the cosine has no maximum, so the peak
is at an end of the travel, and ``cos(beta - 2L) - cos(beta + 2L) = 2 sin(beta) sin(2L) >= 0`` picks
``+L`` (symmetrically ``-L`` where ``beta/2 < -L``).  Of equal peaks (dead downwind, ``beta = +-pi``, or
``beta/2 +- pi`` also within a travel beyond 90 deg) it is ``beta/2`` clipped, the smaller ``|delta_s|``.
"""

from __future__ import annotations

from ..physics.frames import Vector, namespace, vector
from . import allocation

__all__ = ["optimal_sail_angle", "optimal_sail_angle_at"]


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
    ``beta`` (rad, ``[-pi, pi]``, from the bow, positive to port: the apparent wind comes from ``beta``):
    the peak of ``F_s,1`` within the travel ``[-delta_s_max, delta_s_max]`` (rad), ``clip(beta/2, ...)``
    (module docstring; the peak depends on nothing else).  ``beta`` and the travel may be per boat ``(N,)``;
    ``rho_air`` scales the force, not its peak.  A sail whose coefficient model is not (11) is trimmed
    numerically (:func:`sailsim.control.allocation.sail_angle`).
    """
    xp = namespace(beta)
    if sail.model != "paper":
        return allocation.sail_angle(Vector(xp.cos(beta), xp.sin(beta), 0.0), sail, delta_s_max)
    limit = xp.asarray(delta_s_max, dtype=xp.float64)
    return xp.clip(xp.asarray(beta, dtype=xp.float64) / 2.0, -limit, limit)

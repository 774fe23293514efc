"""Rudder allocation and sail trim for any foil coefficient model: numeric, batch-first, JAX-traceable.

With model (11) both have closed forms (:func:`sailsim.control.heading.rudder_allocation`,
:func:`sailsim.control.sail.optimal_sail_angle`), which call these only for the other models.  Both use
the coefficient kernels (:mod:`sailsim.physics.coefficients`) and a fixed number of iterations (no Python
branch on array values), so that they run per boat in a batch and under ``jax.jit``.

- :func:`rudder_allocation`: the rudder's yaw torque under the paper's assumptions of section 4.1 (no
  current, ``l_r << r_r``, small sway: the water comes from ahead at ``|v|``, so the angle of attack is
  ``delta_r`` and ``tau_r,3 = -lambda_r r_r |v|^2 C_L(delta_r)``) is inverted for ``u = tau_r,3 / J33``:
  ``C_L(delta_r) = -J33 u / (lambda_r r_r |v|^2)``, solved on the rising branch of ``C_L`` between its
  first minimum and maximum (:func:`sailsim.physics.coefficients.lift_extremes`) by Newton's method with a
  bisection safeguard.  Beyond the lift's extremes the rudder saturates there, and says so.
- :func:`sail_angle`: the sail angle of largest forward force ``F_s,1`` of the exact force (1) at the
  apparent velocity ``v_as`` (at G, horizontal, as the rule of section 4.2): with ``beta`` the direction
  of ``(v_as,1, v_as,2)`` the angle of attack is ``alpha = delta_s - beta`` and
  ``F_s,1 = -lambda_s |v_as|^2 (C_L(alpha) sin beta + C_D(alpha) cos beta)``.  :func:`search` takes the
  best of fixed angles of attack (every 5 deg, or a table's own), of 90 % and 50 % of the lift's extremes
  (not the extremes themselves, where the drive is stationary) and of the travel's ends; from it and from
  the best candidate at least 20 deg away (another basin) it climbs by three-point parabolic steps of
  shrinking spacing (each keeps the best of its points, so the drive never falls), within the travel.
  The best angle depends only on ``beta``, so for one sail (plain fields, one travel) :func:`sail_angle`
  looks it up in a table of :func:`search` over ``beta`` (made once per sail and travel, in NumPy) and
  polishes it by one step; the rudder's inverse likewise.  The look-ups are written in the array
  namespace, so NumPy, the straight-line tracer and JAX compute the same few operations (a table foil's
  full search is some 20,000 operations of one boat).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..physics.coefficients import coefficients, lift_extremes, trim_angles, with_axis
from ..physics.frames import Vector, namespace, vector, wrap_angle
from ..physics.memo import by_identity

__all__ = ["ALLOCATION_ITERATIONS", "lift_inverse", "plain_fields", "rudder_allocation", "sail_angle",
           "search"]

#: Newton steps of the rudder allocation.
ALLOCATION_ITERATIONS = 5
#: Finite-difference step (rad).
_STEP = 1e-5
#: Spacings of the sail trim's three-point parabolic steps (rad): from 2.5 deg down by about 3 at each step,
#: then ``_STEP`` (a Newton step on finite differences).
_SPACINGS = tuple(math.radians(2.5) / 3.0**k for k in range(7)) + (_STEP,)
#: Entries of the table of best sail angles over the direction of the apparent velocity, and their step (rad).
_TABLE_SIZE = 721
_TABLE_STEP = 2.0 * math.pi / (_TABLE_SIZE - 1)


def _repeat(count: int, body, state, xp):
    """``state = body(k, state)`` for ``k = 0 .. count - 1``: a Python loop, or ``lax.fori_loop`` under JAX
    (one traced body instead of ``count``: a smaller program to compile)."""
    if xp.__name__.startswith("jax"):
        from jax import lax

        return lax.fori_loop(0, count, body, state)
    for k in range(count):
        state = body(k, state)
    return state


def _at(angles, foil):
    """``(C_D, C_L)`` at ``angles`` ``(..., M)``: ``foil``'s per-boat fields paired with the leading axes."""
    return coefficients(angles, with_axis(foil))


def lift_inverse(target, foil, low, high):
    """``(delta, saturated)``: the angle in ``[low, high]`` (rad, ``C_L`` rising on it) where
    ``C_L = target``, or the end whose ``C_L`` the target passes (``saturated`` true)."""
    xp = namespace(target, low, high)
    low, high = xp.asarray(low, dtype=xp.float64), xp.asarray(high, dtype=xp.float64)
    ends = _at(xp.stack(xp.broadcast_arrays(low, high), axis=-1), foil)[1]
    lift_low, lift_high = ends[..., 0], ends[..., 1]
    saturated = (target <= lift_low) | (target >= lift_high)
    goal = xp.clip(target, lift_low, lift_high)
    x = low + (goal - lift_low) * (high - low) / (lift_high - lift_low)  # the secant's root

    def newton(_, state):
        x, a, b = state
        lift = _at(xp.stack([x, x + _STEP], axis=-1), foil)[1]
        residual, slope = lift[..., 0] - goal, (lift[..., 1] - lift[..., 0]) / _STEP
        a, b = xp.where(residual < 0.0, x, a), xp.where(residual > 0.0, x, b)
        step = x - residual / xp.where(slope > 0.0, slope, 1.0)
        return xp.where((slope > 0.0) & (step > a) & (step < b), step, 0.5 * (a + b)), a, b

    x = _repeat(ALLOCATION_ITERATIONS, newton, (x, low + 0.0 * x, high + 0.0 * x), xp)[0]
    return xp.where(target >= lift_high, high, xp.where(target <= lift_low, low, x)), saturated


def rudder_allocation(u, speed, boat, rho_water, speed_floor):
    """``(delta_r, saturated)`` for the yaw control ``u`` (rad/s^2) at the speed ``speed`` (m/s, floored at
    ``speed_floor``), any rudder model: the inversion of the module docstring, clipped to the rudder limit;
    ``saturated`` where the lift cannot give the torque asked or the limit is reached."""
    xp = namespace(u, speed)
    rudder = boat.rudder
    lam = 0.5 * rho_water * rudder.area
    target = -boat.hull.J33 * u / (lam * rudder.r * xp.maximum(speed, speed_floor) ** 2)
    limit = boat.limits.delta_r_max
    low, high = lift_extremes(rudder)
    one = isinstance(limit, (int, float)) and np.ndim(low) == 0 and np.ndim(high) == 0
    if one and plain_fields(rudder):
        low, high = max(float(low), -limit), min(float(high), limit)
        delta_r, saturated = _inverse_looked_up(target, rudder, low, high)
    else:
        delta_r, saturated = lift_inverse(target, rudder, xp.maximum(low, -limit), xp.minimum(high, limit))
    return delta_r, saturated | (xp.abs(delta_r) >= limit)


@by_identity(maxsize=16)
def _lift_table(foil, low: float, high: float):
    """``(lifts, angles, slopes)``: ``C_L`` (rising) on ``_TABLE_SIZE`` angles from ``low`` to ``high``
    (rad), and the slope of the angle in ``C_L`` on each interval (as ``np.interp`` computes it)."""
    angles = np.linspace(low, high, _TABLE_SIZE)
    lifts = coefficients(angles, foil)[1]
    return lifts, angles, (angles[1:] - angles[:-1]) / (lifts[1:] - lifts[:-1])


def _inverse_looked_up(target, foil, low: float, high: float):
    """:func:`lift_inverse` for one foil (plain fields; any namespace): the inverse of :func:`_lift_table`
    by linear interpolation (of 721 points: within about 1e-6 rad; ``np.interp``'s formula, written out so
    that it also traces), then one Newton step (finite differences)."""
    xp = namespace(target)
    lifts, angles, slopes = _lift_table(foil, low, high)
    saturated = (target <= lifts[0]) | (target >= lifts[-1])
    goal = xp.clip(target, lifts[0], lifts[-1])
    k = xp.clip(xp.searchsorted(lifts, goal, side="right") - 1, 0, _TABLE_SIZE - 2)
    x = xp.take(slopes, k) * (goal - xp.take(lifts, k)) + xp.take(angles, k)
    lift = coefficients(xp.stack([x, x + _STEP], axis=-1), foil)[1]
    slope = (lift[..., 1] - lift[..., 0]) / _STEP
    x = xp.clip(x - (lift[..., 0] - goal) / xp.where(slope > 0.0, slope, math.inf), low, high)
    return xp.where(target >= lifts[-1], high, xp.where(target <= lifts[0], low, x)), saturated


def _drive(delta, flow, sail):
    """The drive ``F_s,1 / (lambda |v|^2) = -(C_L sin beta + C_D cos beta)`` at the sail angles ``delta``
    ``(..., M)``; ``flow = (beta, cos beta, sin beta)``, each ``(..., 1)``."""
    beta, beta_cos, beta_sin = flow
    drag, lift = _at(wrap_angle(delta - beta), sail)
    return -(lift * beta_sin + drag * beta_cos)


def _flow(v_as):
    """``(beta, cos beta, sin beta)``, each ``(..., 1)``: the direction of ``(v_as,1, v_as,2)``."""
    xp = namespace(v_as.x, v_as.y)
    v1, v2 = xp.asarray(v_as.x)[..., None], xp.asarray(v_as.y)[..., None]
    inverse = 1.0 / xp.maximum(xp.sqrt(v1 * v1 + v2 * v2), 1e-300)
    return xp.atan2(v2, v1), v1 * inverse, v2 * inverse


def _best(candidates, drive):
    """The candidate ``(..., 1)`` of largest drive along the last axis."""
    xp = namespace(candidates)
    return xp.take_along_axis(candidates, xp.argmax(drive, axis=-1)[..., None], axis=-1)


def sail_angle(v_as, sail, delta_s_max):
    """The sail angle ``delta_s`` (rad) of largest forward force for the apparent velocity ``v_as`` (body
    frame, a :class:`~sailsim.physics.frames.Vector` or ``(..., 3)``, m/s), within
    ``[-delta_s_max, delta_s_max]``, any sail model (module docstring):
    looked up for one sail and one travel (fields of numbers and tuples), else searched."""
    v_as = vector(v_as)
    if isinstance(delta_s_max, (int, float)) and plain_fields(sail):
        return _looked_up(v_as, sail, float(delta_s_max))
    return search(v_as, sail, delta_s_max)


def plain_fields(part) -> bool:
    """Whether the fields of ``part`` (a dataclass: a foil, the limits) are plain numbers, strings and
    tuples: one for every boat, in NumPy (a foil's trim and lift inverse are then looked up)."""
    plain = (int, float, str, tuple, type(None))
    return all(isinstance(getattr(part, f.name), plain) for f in dataclasses.fields(part))


@by_identity(maxsize=16)
def _table(sail, delta_s_max: float) -> np.ndarray:
    """The best sail angle (rad) of :func:`search` at ``beta`` = -pi, -pi + ``_TABLE_STEP``, ..., pi."""
    beta = np.linspace(-math.pi, math.pi, _TABLE_SIZE)
    return search(Vector(np.cos(beta), np.sin(beta), 0.0), sail, delta_s_max)


def _looked_up(v_as, sail, delta_s_max: float):
    """:func:`sail_angle` from :func:`_table` (one sail of plain fields, one travel; any namespace): the
    best of the two neighbouring entries and their linear interpolation (exact where the best angle is
    linear in ``beta``, as with (11)), then one parabolic step on finite differences (a Newton step),
    reaching as far as a step of the table."""
    table = _table(sail, delta_s_max)
    flow = _flow(v_as)
    xp = namespace(flow[0])
    position = (flow[0] + math.pi) * ((_TABLE_SIZE - 1) / (2.0 * math.pi))
    k = xp.clip(xp.astype(position, xp.int64), 0, _TABLE_SIZE - 2)
    left, right = xp.take(table, k), xp.take(table, k + 1)
    candidates = xp.concat([left + (position - k) * (right - left), left, right], axis=-1)
    drive = _drive(candidates, flow, sail)
    x, value = _parabolic(_best(candidates, drive), _best(drive, drive), _STEP, _TABLE_STEP,
                          np.asarray(delta_s_max)[..., None], flow, sail)
    return x[..., 0]


def search(v_as, sail, delta_s_max):
    """:func:`sail_angle` by the search of the module docstring (any namespace; per-boat sails, travels)."""
    v_as = vector(v_as)
    flow = _flow(v_as)
    beta, beta_cos, beta_sin = flow
    xp = namespace(beta)
    limit = xp.asarray(delta_s_max, dtype=xp.float64)[..., None]
    # fixed candidates: their coefficients are one sail's (or one per boat), not one per boat and angle;
    # |wrap(alpha + beta)| <= limit where cos(alpha + beta) >= cos(limit)
    grid = xp.asarray(trim_angles(sail), dtype=xp.float64)
    drag, lift = _at(grid, sail)
    admissible = xp.cos(grid) * beta_cos - xp.sin(grid) * beta_sin >= xp.cos(limit)
    grid_drive = xp.where(admissible, -(lift * beta_sin + drag * beta_cos), -math.inf)
    # per boat: fractions of the lift's extremes and the travel's ends, brought within the travel
    fractions = [xp.asarray(f * a, dtype=xp.float64) for a in lift_extremes(sail) for f in (0.9, 0.5)]
    extremes = xp.stack(xp.broadcast_arrays(*fractions), axis=-1)
    own = xp.concat([xp.clip(wrap_angle(extremes + beta), -limit, limit), -limit + 0.0 * beta,
                     limit + 0.0 * beta], axis=-1)
    candidates = xp.concat([wrap_angle(grid + beta), own], axis=-1)
    drive = xp.concat([grid_drive + 0.0 * beta, _drive(own, flow, sail)], axis=-1)
    # two starts: the best candidate, and the best one at least 20 deg from it (another basin)
    first = _best(candidates, drive)
    far = xp.abs(wrap_angle(candidates - first)) >= math.radians(20.0)
    second = _best(candidates, xp.where(far, drive, -math.inf))
    x = xp.clip(xp.concat([first, second], axis=-1), -limit, limit)
    spacings = xp.asarray(_SPACINGS)

    def climb(k, state):
        return _parabolic(*state, spacings[k], 4.0 * spacings[k], limit, flow, sail)

    x, value = _repeat(len(_SPACINGS), climb, (x, _drive(x, flow, sail)), xp)
    return _best(x, value)[..., 0]


def _parabolic(x, value, spacing, reach, limit, flow, sail):
    """One climbing step from the starts ``x`` ``(..., S)`` of drive ``value``: the drive at two more points
    ``spacing`` apart, ``x -+ spacing`` (``x + spacing, x + 2 spacing`` or ``x - 2 spacing, x - spacing``
    where the travel ends nearer) and at the vertex of the parabola through the three, at most ``reach``
    from ``x``; ``(x, value)`` of the best of these four."""
    xp = namespace(x)
    low, high = x - spacing < -limit, x + spacing > limit
    first = xp.where(low, 1.0, xp.where(high, -2.0, -1.0))  # offsets of the two points, in spacings
    second = first + xp.where(low | high, 1.0, 2.0)
    points = x[..., None] + spacing * xp.stack([first, second], axis=-1)
    g = _drive(points, tuple(f[..., None] for f in flow), with_axis(sail))  # (..., S, 2)
    # g(x + u spacing) = value + b u + c u^2 through the three points
    rise_first, rise_second = (g[..., 0] - value) / first, (g[..., 1] - value) / second
    c = (rise_second - rise_first) / (second - first)
    b = rise_first - c * first
    concave = c < 0.0
    shift = xp.where(concave, -0.5 * b / xp.where(concave, c, -1.0), 0.0) * spacing
    vertex = xp.clip(x + xp.clip(shift, -reach, reach), -limit, limit)
    candidates = xp.concat([x[..., None], points, vertex[..., None]], axis=-1)
    drives = xp.concat([value[..., None], g, _drive(vertex, flow, sail)[..., None]], axis=-1)
    index = xp.argmax(drives, axis=-1)[..., None]
    best = xp.take_along_axis(candidates, index, axis=-1)[..., 0]
    return best, xp.take_along_axis(drives, index, axis=-1)[..., 0]

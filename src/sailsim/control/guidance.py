"""Mission guidance: the heading-level controller that sails N boats through their waypoints.

The guidance is sampled (``[mission] rate``, Hz).  At each sample it reads the boat's observation
(:class:`sailsim.control.interface.Observation`: position ``x, y``, heading ``psi``, speed through the
water ``stw`` and where the true wind comes from, ``twd``), updates its explicit state
(:class:`GuidanceState`, passed in and returned by the pure function :func:`guide`) and commands the
reference heading ``psi_ref`` (a :class:`sailsim.control.interface.HeadingCommand`), held until the next
sample and tracked by :class:`sailsim.control.heading.HeadingController`.  Every rule is written with
``where`` on ``(N,)`` arrays, so N boats (each with its own marks and settings) are guided at once, and
``jax.jit`` traces it.

Angles are measured like ``psi`` (rad, counter-clockwise from North); ``theta`` is where the true wind
comes from, ``off = wrap(psi - theta)`` a heading's angle from it.  ``side = +1`` means a heading to
the left of the wind (``off >= 0``: the wind comes over starboard, starboard tack), ``-1`` port tack.
The course ``chi`` is the bearing of the active mark, or with ``lookahead > 0`` the line-of-sight
course back onto the leg from the previous mark (the start for the first leg).  Then:

- ``|wrap(chi - theta)| < no_go`` (mark upwind, **beat**): close-hauled, ``psi_ref = theta + side no_go``;
  tack (``side = -side``) when the boat has crossed the corridor, ``-side L >= corridor`` with ``L``
  the mark's offset across the wind (positive to the left of the upwind direction): sailing on
  ``side`` makes ``side L`` decrease, so a tack needs a crossing of the whole band ``2 corridor`` (the
  hysteresis).  When the mark comes out of the zone on the other side (the layline) the boat is on a
  **reach** towards it: that turn is the last tack;
- ``run_no_go > 0`` and ``|wrap(chi - theta)| > pi - run_no_go`` (**run**): the same downwind, broad
  reaches ``psi_ref = theta + side (pi - run_no_go)`` and gybes;
- else (**reach**): ``psi_ref = chi``, ``side`` the side of the course;
- a mark is reached within ``radius``: the next one becomes active; after the last one the boat
  **holds** its reference heading, or with ``station_keeping`` keeps the last mark active and holds
  its heading only while within ``radius`` of it (it sails through the circle, turns back, ...);
- in irons (speed through the water below ``stall_speed`` and ``|off| < no_go`` for ``stall_time``)
  it **recovers**: ``psi_ref = theta + side pi/2`` (a beam reach on the side the bow is on, updated
  once the bow is more than ``no_go / 2`` off the wind) until its speed is back to ``recover_speed``
  with the heading out of the no-go zone; meanwhile its command says not to ``integrate``, which holds
  the heading controller's disturbance estimate at zero (else it winds up while the rudder has no
  authority).

``mode`` codes (trajectory column ``mode``): 0 reach, 1 beat, 2 run, 3 recover, 4 hold
(:data:`MODES`); column ``waypoint``: the active mark's index, ``len(waypoints)`` once all are reached.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..physics.frames import namespace, stack, wrap_angle
from .interface import HeadingCommand

__all__ = ["REACH", "BEAT", "RUN", "RECOVER", "HOLD", "MODES", "GuidanceState", "initial_state", "guide",
           "Guidance"]

REACH, BEAT, RUN, RECOVER, HOLD = range(5)
#: Mode code -> name.
MODES = ("reach", "beat", "run", "recover", "hold")


class GuidanceState(NamedTuple):
    """The guidance's whole state, each field ``(N,)``: ``index`` of the active mark (int), ``mode`` (an
    int code of :data:`MODES`), ``side`` (+1 starboard tack, -1 port tack), ``timer`` (s spent in irons so
    far), ``psi_ref`` (rad) and ``origin`` ``(N, 2)``, the start ``(north, west)`` of the current leg (m)."""

    index: object
    mode: object
    side: object
    timer: object
    psi_ref: object
    origin: object


def _side(xp, angle):
    """+1 where ``angle >= 0`` (the wind over starboard), else -1."""
    return xp.where(angle >= 0.0, 1.0, -1.0)


def initial_state(observation) -> GuidanceState:
    """The state before the first sample: first mark active, reaching, on the tack the bow is on,
    holding the current heading, the leg starting where the boat is."""
    o = observation
    xp = namespace(o.psi)
    zero = xp.zeros_like(o.psi)
    return GuidanceState(xp.zeros(o.psi.shape, dtype=xp.int64), xp.full(o.psi.shape, REACH, dtype=xp.int64),
                         _side(xp, wrap_angle(o.psi - o.twd)), zero, o.psi + zero, stack([o.x, o.y]))


def _pick(xp, marks, index):
    """The mark ``marks[index]`` of each boat ``(N, 2)`` (zeros where ``index`` is past the last)."""
    chosen = xp.arange(marks.shape[-2]) == index[..., None]
    return xp.sum(xp.where(chosen[..., None], marks, 0.0), axis=-2)


def _course(xp, mission, origin, target, o):
    """Bearing of ``target`` ``(N, 2)`` from the boat, or with ``lookahead > 0`` the line-of-sight course
    ``chi = chi_leg - atan(e / lookahead)`` onto the leg ``origin -> target`` (``e``: the boat's offset
    to the left of the leg, m); a leg shorter than ``radius`` is not followed."""
    leg_n, leg_w = target[..., 0] - origin[..., 0], target[..., 1] - origin[..., 1]
    length = xp.hypot(leg_n, leg_w)
    bearing = xp.atan2(target[..., 1] - o.y, target[..., 0] - o.x)
    follow = (mission.lookahead > 0.0) & (length >= mission.radius)
    safe_length = xp.where(follow, length, 1.0)
    e = (-leg_w * (o.x - origin[..., 0]) + leg_n * (o.y - origin[..., 1])) / safe_length
    lookahead = xp.where(follow, mission.lookahead, 1.0)
    return xp.where(follow, xp.atan2(leg_w, leg_n) - xp.atan(e / lookahead), bearing)


def guide(mission, state: GuidanceState, o, dt: float) -> GuidanceState:
    """One guidance sample: the new state (its ``psi_ref`` the reference until the next sample) from
    the previous one and the observation ``o``; ``mission`` a :class:`sailsim.scenario.Mission` (fields
    scalars, or per boat ``(N,)``, ``waypoints`` ``(M, 2)`` or ``(N, M, 2)``), ``dt`` the sample period (s).
    The rules are those of the module docstring."""
    xp = namespace(o.psi)
    theta = o.twd
    off = wrap_angle(o.psi - theta)
    no_go, pi = mission.no_go, math.pi
    # in irons: recovering, or entering a recovery
    recovering = state.mode == RECOVER
    side_recovering = xp.where(xp.abs(off) > no_go / 2, _side(xp, off), state.side)
    still = recovering & ((o.stw < mission.recover_speed) | (xp.abs(off) < no_go))
    stalled = (o.stw < mission.stall_speed) & (xp.abs(off) < no_go)
    timer = xp.where(recovering, state.timer, xp.where(stalled, state.timer + dt, 0.0))
    entering = ~recovering & (timer >= mission.stall_time)
    side_entering = xp.where(off != 0.0, _side(xp, off), state.side)
    side = xp.where(recovering, side_recovering, state.side)
    # marks
    marks = xp.asarray(mission.waypoints, dtype=xp.float64)
    last = marks.shape[-2] - 1
    index, origin = state.index, state.origin
    keep_last = (xp.asarray(mission.station_keeping) != 0) & (index == last)
    active = _pick(xp, marks, index)
    reached = (index <= last) & ~keep_last & (xp.hypot(active[..., 0] - o.x, active[..., 1] - o.y)
                                             < mission.radius)
    index = index + xp.astype(reached, index.dtype)
    origin = xp.where(reached[..., None], active, origin)
    final = marks[..., last, :]
    within_last = xp.hypot(final[..., 0] - o.x, final[..., 1] - o.y) < mission.radius
    hold = (index > last) | (keep_last & within_last)
    target = _pick(xp, marks, index)
    across = -(target[..., 0] - o.x) * xp.sin(theta) + (target[..., 1] - o.y) * xp.cos(theta)  # L, m
    chi = _course(xp, mission, origin, target, o)
    relative = wrap_angle(chi - theta)
    beat = xp.abs(relative) < no_go
    run = ~beat & (xp.abs(relative) > pi - mission.run_no_go)
    tacked = xp.where(-side * across >= mission.corridor, -side, side)
    angle = xp.where(beat, no_go, pi - mission.run_no_go)
    sailing_mode = xp.where(beat, BEAT, xp.where(run, RUN, REACH))
    sailing_side = xp.where(beat | run, tacked, _side(xp, relative))
    sailing_ref = xp.where(beat | run, theta + tacked * angle, chi)
    # the first rule that applies: still recovering, entering a recovery, holding, sailing
    beam = wrap_angle(theta + xp.where(still, side_recovering, side_entering) * (pi / 2))
    ends = still | entering
    mode = xp.where(still | entering, RECOVER, xp.where(hold, HOLD, sailing_mode))
    new_side = xp.where(still, side_recovering, xp.where(entering, side_entering,
                                                         xp.where(hold, side, sailing_side)))
    psi_ref = xp.where(ends, beam, xp.where(hold, state.psi_ref, wrap_angle(sailing_ref)))
    return GuidanceState(xp.where(ends, state.index, index), xp.astype(mode, state.mode.dtype), new_side,
                         xp.where(entering, 0.0, timer), psi_ref,
                         xp.where(ends[..., None], state.origin, origin))


class Guidance:
    """:func:`guide` as a heading-level controller (the interface of :mod:`sailsim.control.interface`),
    sampled every ``1 / mission.rate`` s; its :class:`HeadingCommand` holds the disturbance estimate at 0
    during a recovery.  Trajectory columns: ``waypoint`` (active index), ``mode`` (code of :data:`MODES`).
    """

    def __init__(self, mission):
        self.mission = mission
        self.period = 1.0 / float(mission.rate)

    def init(self, observation) -> GuidanceState:
        return initial_state(observation)

    def step(self, state, t, observation):
        state = guide(self.mission, state, observation, self.period)
        return state, HeadingCommand(state.psi_ref, 0.0, 0.0, state.mode != RECOVER)

    def outputs(self, state, t, observation) -> dict:
        xp = namespace(state.psi_ref)
        return {"waypoint": xp.astype(state.index, xp.float64), "mode": xp.astype(state.mode, xp.float64)}

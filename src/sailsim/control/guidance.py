"""Mission guidance: the layer above the heading controller that sails a list of waypoints.

The guidance is sampled (``[mission] rate``, Hz).  At each sample it reads the boat (position,
heading, speed through the water) and the true wind at the boat, updates its explicit state
(:class:`GuidanceState`, a value passed in and returned by the pure function :func:`guide`) and sets
the reference heading ``psi_ref`` that the heading controller (19)-(22) follows until the next sample.

Angles are measured like ``psi`` (rad, counter-clockwise from North); ``theta`` is where the true wind
comes from, ``off = wrap(psi - theta)`` a heading's angle from it.  ``side = +1`` means a heading to
the left of the wind (``off > 0``: the wind comes over starboard, starboard tack), ``-1`` port tack.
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
  with the heading out of the no-go zone; meanwhile the heading controller's disturbance estimate is
  held at zero (:meth:`Guidance.estimating`), else it winds up while the rudder has no authority.

``mode`` codes (trajectory column ``mode``): 0 reach, 1 beat, 2 run, 3 recover, 4 hold
(:data:`MODES`); column ``waypoint``: the active mark's index, ``len(waypoints)`` once all are reached.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..physics.frames import direction_from, to_inertial, wrap_angle, yawed

__all__ = ["REACH", "BEAT", "RUN", "RECOVER", "HOLD", "MODES", "GuidanceState", "Observation", "initial_state",
           "guide", "Guidance"]

REACH, BEAT, RUN, RECOVER, HOLD = range(5)
#: Mode code -> name.
MODES = ("reach", "beat", "run", "recover", "hold")


class GuidanceState(NamedTuple):
    """The guidance's whole state: ``index`` of the active mark, ``mode`` (a code of :data:`MODES`),
    ``side`` (+1 starboard tack, -1 port tack), ``timer`` (s spent in irons so far), ``psi_ref`` (rad)
    and ``origin``, the start ``(north, west)`` of the current leg (m)."""

    index: int
    mode: int
    side: int
    timer: float
    psi_ref: float
    origin: tuple[float, float]


class Observation(NamedTuple):
    """What the guidance reads: position ``north``, ``west`` of G (m), heading ``psi`` (rad), horizontal
    ``speed`` through the water (m/s) and ``wind_direction``, where the true wind comes from (rad)."""

    north: float
    west: float
    psi: float
    speed: float
    wind_direction: float


def _side(angle: float) -> int:
    return 1 if angle >= 0.0 else -1


def initial_state(observation: Observation) -> GuidanceState:
    """The state before the first sample: first mark active, reaching, on the tack the bow is on,
    holding the current heading, the leg starting where the boat is."""
    o = observation
    return GuidanceState(0, REACH, _side(wrap_angle(o.psi - o.wind_direction)), 0.0, o.psi, (o.north, o.west))


def _distance(mark, o: Observation) -> float:
    return math.hypot(mark[0] - o.north, mark[1] - o.west)


def _course(mission, origin, target, o: Observation) -> float:
    """Bearing of ``target`` from the boat, or with ``lookahead > 0`` the line-of-sight course
    ``chi = chi_leg - atan(e / lookahead)`` onto the leg ``origin -> target`` (``e``: the boat's offset
    to the left of the leg, m); a leg shorter than ``radius`` is not followed."""
    leg_n, leg_w = target[0] - origin[0], target[1] - origin[1]
    length = math.hypot(leg_n, leg_w)
    if mission.lookahead == 0.0 or length < mission.radius:
        return math.atan2(target[1] - o.west, target[0] - o.north)
    e = (-leg_w * (o.north - origin[0]) + leg_n * (o.west - origin[1])) / length
    return math.atan2(leg_w, leg_n) - math.atan(e / mission.lookahead)


def guide(mission, state: GuidanceState, o: Observation, dt: float) -> GuidanceState:
    """One guidance sample: the new state (its ``psi_ref`` the reference until the next sample) from
    the previous one and the observation; ``mission`` a :class:`sailsim.scenario.Mission`, ``dt`` the
    sample period (s).  The rules are those of the module docstring."""
    theta = o.wind_direction
    off = float(wrap_angle(o.psi - theta))
    if state.mode == RECOVER:
        side = _side(off) if abs(off) > mission.no_go / 2 else state.side
        if o.speed < mission.recover_speed or abs(off) < mission.no_go:
            return state._replace(side=side, psi_ref=float(wrap_angle(theta + side * math.pi / 2)))
        state = state._replace(mode=REACH, side=side)
    else:
        timer = state.timer + dt if o.speed < mission.stall_speed and abs(off) < mission.no_go else 0.0
        if timer >= mission.stall_time:
            side = _side(off) if off != 0.0 else state.side
            return state._replace(mode=RECOVER, side=side, timer=0.0,
                                  psi_ref=float(wrap_angle(theta + side * math.pi / 2)))
        state = state._replace(timer=timer)

    marks, last = mission.waypoints, len(mission.waypoints) - 1
    index, origin = state.index, state.origin
    keep_last = mission.station_keeping and index == last
    if index <= last and not keep_last and _distance(marks[index], o) < mission.radius:
        index, origin = index + 1, marks[index]
    if index > last or (keep_last and _distance(marks[last], o) < mission.radius):
        return state._replace(index=index, mode=HOLD, origin=origin)
    target = marks[index]
    across = -(target[0] - o.north) * math.sin(theta) + (target[1] - o.west) * math.cos(theta)  # L, m
    chi = _course(mission, origin, target, o)
    relative = float(wrap_angle(chi - theta))
    side = state.side
    if abs(relative) < mission.no_go or abs(relative) > math.pi - mission.run_no_go:
        mode, angle = (BEAT, mission.no_go) if abs(relative) < mission.no_go else (RUN, math.pi - mission.run_no_go)
        if -side * across >= mission.corridor:
            side = -side
        psi_ref = theta + side * angle
    else:
        mode, side, psi_ref = REACH, _side(relative), chi
    return GuidanceState(index, mode, side, state.timer, float(wrap_angle(psi_ref)), origin)


class Guidance:
    """:func:`guide` as the reference generator of :class:`sailsim.control.heading.HeadingController`
    (the protocol of :class:`sailsim.control.reference.TimedReference`), sampled every ``period`` s.

    ``mission`` a :class:`sailsim.scenario.Mission`; ``kinematics`` the model's state -> (R, v, omega)
    map.  Trajectory columns: ``waypoint`` (active index), ``mode`` (code of :data:`MODES`).
    """

    def __init__(self, mission, kinematics):
        self.mission, self.kinematics = mission, kinematics
        self.period = 1.0 / mission.rate

    def observe(self, plant, wind, current) -> Observation:
        """The :class:`Observation` of plant state ``plant`` ``(n,)`` in ``wind``, ``current`` (inertial (3,), m/s)."""
        kin = self.kinematics(plant)
        through_water = yawed(plant[2], to_inertial(kin.R, kin.v) - np.asarray(current))
        return Observation(float(plant[0]), float(plant[1]), float(plant[2]),
                           math.hypot(through_water[0], through_water[1]), float(direction_from(np.asarray(wind))))

    def initial(self, t, plant, wind, current) -> GuidanceState:
        return initial_state(self.observe(plant, wind, current))

    def step(self, state, t, plant, wind, current) -> GuidanceState:
        return guide(self.mission, state, self.observe(plant, wind, current), self.period)

    def at(self, state, t):
        """``(psi_r, psi_r_dot, psi_r_ddot)``: the held ``psi_ref``, no rate."""
        return state.psi_ref, 0.0, 0.0

    def estimating(self, state) -> bool:
        """Whether the heading controller's disturbance estimate runs: not during a recovery."""
        return state.mode != RECOVER

    def breakpoints(self, t_final: float) -> np.ndarray:
        return np.zeros(0)

    def outputs(self, state) -> dict[str, float]:
        return {"waypoint": float(state.index), "mode": float(state.mode)}

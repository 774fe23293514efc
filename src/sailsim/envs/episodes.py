"""The pure core of every environment: N episodes of one task as a state, and the functions on it.

:class:`Episodes` holds an environment's configuration (the scenario's boat, model, wind, current,
actuators, sensors; the task; the control period, episode length and action mode) and its pure,
batch-first functions of an :class:`EpisodeState`: :meth:`~Episodes.start` (episodes from their draws),
:meth:`~Episodes.step` (one control period), :meth:`~Episodes.observe`, :meth:`~Episodes.reward`,
:meth:`~Episodes.terminal`, :meth:`~Episodes.truncated`.  They are written against the array namespace,
so the Gymnasium environment (N = 1), the native vector environment (N boats in one call of the
batched engine) and the JAX functional environment (traced) are thin shells around the same code.

Observation (a ``Box``, float64; angles wrapped to ``[-pi, pi)``), what the boat measures, through the
scenario's ``[sensors]`` when it has them (:data:`COMMON` then the task's columns, see ``docs/envs.md``).
Action (a ``Box`` in ``[-1, 1]``, float32): ``action = "direct"``: ``(sail, rudder)``, the angles
``delta_s = a0 delta_s_max``, ``delta_r = a1 delta_r_max`` held over the period; ``action =
"heading"``: ``(course,)``, the heading reference ``psi_ref = twd + pi a0`` (``twd`` the measured true
wind direction at the period's start) tracked by the built-in heading controller.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..control import heading_controller
from ..environment import current_model
from ..io import InputError, _as_table, read_toml, scenario_from_dict
from ..models import get_model
from ..physics.frames import namespace, wrap_angle
from ..presets import PRESETS
from ..scenario import HeadingControl, Scenario
from ..sim.batch import _multiple
from .engine import CommandSetpoint, HeadingSetpoint, Stepper
from .tasks import TASKS, off_wind
from .wind import WindModel

__all__ = ["ACTIONS", "COMMON", "EpisodeState", "Episodes", "env_scenario"]

#: Action modes.
ACTIONS = ("direct", "heading")

#: The observation's first columns, every task: position from the start (m, North, West), heading, heel,
#: pitch (rad), surge, sway (m/s), yaw rate (rad/s), speed through the water, speed over ground (m/s),
#: course over ground (rad), apparent wind speed (m/s) and angle (rad, from, off the bow, positive to
#: port), true wind speed (m/s) and direction (rad, from), the actual sail and rudder angles (rad), the
#: fraction of the episode left.
COMMON = ("x", "y", "psi", "phi", "theta", "u", "v", "r", "stw", "sog", "cog", "aws", "awa", "tws", "twd",
          "delta_s", "delta_r", "time_left")
_ANGLES = ("psi", "phi", "theta", "cog", "twd")  # wrapped; awa already lies in [-pi, pi]
_SPEEDS = ("stw", "sog", "aws", "tws")


class EpisodeState(NamedTuple):
    """N episodes: ``y`` ``(N, m)`` and ``hold`` the engine's (:mod:`sailsim.sim.core`), ``failed`` ``(N,)``
    (the state became non-finite), ``k`` ``(N,)`` control periods done, ``seed`` ``(N,)`` uint64 (the
    episode's noise: gusts, sensors), ``offset`` ``(N,)`` its wind direction's offset (rad), ``gust``,
    ``shift`` ``(N, 2)`` the wind's processes around period ``k`` (:mod:`sailsim.envs.wind`), ``goal``
    the task's (:mod:`sailsim.envs.tasks`)."""

    y: Any
    hold: Any
    failed: Any
    k: Any
    seed: Any
    offset: Any
    gust: Any
    shift: Any
    goal: Any


def env_scenario(scenario=None, source: str = "environment", **overrides) -> Scenario:
    """The validated :class:`Scenario` of an environment: ``scenario`` a scenario file, a table (dict) or a
    :class:`Scenario` (None: the default boat in 5 m/s of wind from North), with ``overrides`` (None
    ones ignored): ``boat`` (a preset name, a boat file, a table or a :class:`sailsim.params.Boat`),
    ``model``, ``forces``, and ``wind``, ``current``, ``actuators``, ``sensors`` (tables or dataclasses).
    Bad values raise :class:`sailsim.io.InputError` naming ``source`` (or the file) and the field."""
    base_dir: str | Path = "."
    if scenario is None:
        data = {"boat": {"preset": "default"}, "wind": {"speed": 5.0}}
    elif isinstance(scenario, (str, os.PathLike)):
        data, source, base_dir = read_toml(scenario), str(scenario), Path(scenario).parent
    elif isinstance(scenario, dict):
        data = dict(scenario)
    elif isinstance(scenario, Scenario):
        data = _as_table(scenario)
    else:
        kind = type(scenario).__name__
        raise InputError(source, "scenario", kind, "a scenario file, table or sailsim.Scenario",
                         problem=f"got a {kind}")
    for key, value in overrides.items():
        if value is None:
            continue
        if key == "boat" and isinstance(value, (str, os.PathLike)):
            value = {"preset": value} if value in PRESETS else {"file": str(Path(value).resolve())}
        data[key] = _as_table(value) if dataclasses.is_dataclass(value) else value
    return scenario_from_dict(data, source, base_dir)


def _is_multiple(value, step) -> bool:
    try:
        _multiple(value, step, "")
    except (TypeError, ValueError):
        return False
    return True


class Episodes:
    """N episodes of ``task`` (a key of :data:`sailsim.envs.tasks.TASKS`) in ``scenario`` (its boat, model,
    forces, environment, wind, current, actuators, sensors, and with ``[control] mode = "heading"`` the
    gains of the heading-level action; its duration, initial state, mission and solver are not used).

    ``control_period`` (s, a multiple of ``dt``); ``episode_length`` (s, a multiple of the period; None: the
    task's); ``action`` one of :data:`ACTIONS`; ``dt`` the RK4 step (s); ``random_wind_direction``: each
    episode turns the scenario's wind by a uniform angle (else it blows as the scenario says);
    ``initial_speed`` (m/s) the surge at the start, on a heading 60 to 180 deg off the wind;
    ``task_options`` the task's own (see its class).
    """

    #: (sailsim.sim.programs) the NumPy steps' controller, its setpoint the last action; the last observations
    _MEMOS = ("_kept", "_seen")

    def __init__(self, task: str, scenario: Scenario, *, control_period: float = 0.5,
                 episode_length: float | None = None, action: str = "direct", dt: float = 0.05,
                 random_wind_direction: bool = True, initial_speed: float = 0.5, source: str = "environment",
                 **task_options):
        if action not in ACTIONS:
            raise InputError(source, "action", action, f"one of {', '.join(ACTIONS)}")
        for name, value in (("control_period", control_period), ("dt", dt)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(source, name, value, "a finite number > 0 (s)")
        if not _is_multiple(control_period, dt):
            raise InputError(source, "control_period", control_period,
                             f"a positive multiple of dt = {dt!r} (s)")
        episode_length = TASKS[task].episode_length if episode_length is None else episode_length
        if not _is_multiple(episode_length, control_period):
            raise InputError(source, "episode_length", episode_length,
                             f"a positive multiple of control_period = {control_period!r} (s)")
        self.n_steps = _multiple(episode_length, control_period, "episode_length")
        allowed = set(inspect.signature(TASKS[task]).parameters) - {"episode_length", "period"}
        for name in sorted(set(task_options) - allowed):
            raise InputError(source, name, problem=f"unknown option {name!r}",
                             expected=f"one of the {task} task's: {', '.join(sorted(allowed)) or 'none'}")
        try:
            self.task = TASKS[task](episode_length, control_period, **task_options)
        except ValueError as error:
            raise InputError(source, "", problem=str(error)) from None
        self.source, self.scenario, self.action = source, scenario, action
        self.period, self.dt = float(control_period), float(dt)
        self.random_wind_direction, self.initial_speed = random_wind_direction, float(initial_speed)
        self.model = get_model(scenario.model)
        self.boat, self.environment = scenario.boat, scenario.environment
        current = scenario.current
        self.current = (current_model(current) if current.model != "constant"
                        else current_model(current).velocity)
        self.sensors = scenario.sensors
        self.gains = scenario.control if isinstance(scenario.control, HeadingControl) else HeadingControl()
        # the controller and setpoint of every NumPy step (the setpoint set before each period, read only
        # at its samples): the engines of the steps share the derivative's code (sailsim.sim.straight)
        self._kept = self._controller()
        probe = self._kept[0]
        self._seen: tuple = ()  # ((state, its _observations), ...), the latest first
        try:
            self.wind = WindModel(scenario.wind, self.period, self.n_steps * self.period + self.period)
            self.stepper = Stepper(self.model, self.boat, self.environment, self.current,
                                   actuators=scenario.actuators, sensors=self.sensors,
                                   exact=scenario.forces == "exact",
                                   dt=self.dt, period=self.period, controller_period=probe.period)
        except ValueError as error:
            raise InputError(source, "control_period", control_period, str(error)) from None
        limits = self.boat.limits
        self.action_scale = ((limits.delta_s_max, limits.delta_r_max) if action == "direct" else (math.pi,))
        self.names = COMMON + self.task.names
        self.low, self.high = self._bounds()

    # --------------------------------------------------------------------------------- spaces

    @property
    def draws(self) -> int:
        """Uniform draws per episode: wind offset, the start's tack and angle, then the task's."""
        return 3 + self.task.draws

    def _bounds(self):
        limits = self.boat.limits
        low = {name: -math.inf for name in COMMON}
        high = {name: math.inf for name in COMMON}
        for name in _ANGLES + ("awa",):
            low[name], high[name] = -math.pi, math.pi
        for name in _SPEEDS:
            low[name] = 0.0
        low["delta_s"], high["delta_s"] = -limits.delta_s_max, limits.delta_s_max
        low["delta_r"], high["delta_r"] = -limits.delta_r_max, limits.delta_r_max
        low["time_left"], high["time_left"] = 0.0, 1.0
        return (np.array([low[n] for n in COMMON] + list(self.task.low)),
                np.array([high[n] for n in COMMON] + list(self.task.high)))

    @property
    def action_size(self) -> int:
        return len(self.action_scale)

    # ------------------------------------------------------------------------------ the engine

    def _controller(self):
        """``(controller, its setpoint)`` for the action mode (the setpoint's values set later)."""
        if self.action == "direct":
            setpoint = CommandSetpoint(self.period)
            return setpoint, setpoint
        setpoint = HeadingSetpoint(self.period)
        return heading_controller(self.gains, self.boat, self.environment, setpoint), setpoint

    def _engine(self, state: EpisodeState, xp):
        count = state.k.shape[0]
        controller, setpoint = self._kept if xp is np else self._controller()  # JAX's: of each trace
        sensors = self.sensors
        if sensors is not None:
            seed = state.seed ^ xp.asarray(sensors.seed, dtype=xp.uint64)
            sensors = dataclasses.replace(sensors, seed=seed)
        wind = self.wind.episode_wind(state.offset, state.gust, state.shift, state.k, xp)
        engine = self.stepper.engine(count, wind, controller, sensors)
        engine.kept_controller = xp is np
        return engine, setpoint

    def _time(self, state: EpisodeState):
        return state.k * self.stepper.steps * self.dt

    # ------------------------------------------------------------------------------- the functions

    def start(self, u, seed) -> EpisodeState:
        """N new episodes from their uniform draws ``u`` ``(N, draws)`` and noise seeds ``seed`` ``(N,)``
        (uint64): the boat at the origin, ``initial_speed`` ahead on a heading 60 to 180 deg off the wind."""
        xp = namespace(u)
        count = u.shape[0]
        zero = xp.zeros(count)
        seed = seed ^ xp.asarray(getattr(self.scenario.wind, "seed", 0), dtype=xp.uint64)
        offset = (2.0 * math.pi * u[:, 0] - math.pi) if self.random_wind_direction else zero
        gust, shift = self.wind.initial(seed, xp)
        k = xp.zeros(count, dtype=xp.int64)
        twd0 = self.wind.episode_wind(offset, gust, shift, k, xp).at(zero)[1]  # with the shift at t = 0
        names = self.model.state_names
        psi0 = off_wind(twd0, u[:, 1], u[:, 2], math.radians(60.0))
        columns = [psi0 if n == "psi" else zero + self.initial_speed if n == "u" else zero for n in names]
        state = EpisodeState(None, None, xp.zeros(count, dtype=bool), k, seed, offset, gust, shift,
                             self.task.goal(u[:, 3:], twd0 - shift[:, 0]))  # the goal: by the mean wind
        engine, _ = self._engine(state, xp)
        y, hold = self.stepper.begin(engine, xp.stack(columns, axis=1))
        return state._replace(y=y, hold=hold)

    def step(self, state: EpisodeState, action) -> EpisodeState:
        """The episodes one control period on under ``action`` ``(N, action_size)`` (clipped to [-1, 1])."""
        xp = namespace(state.y)
        action = xp.clip(xp.asarray(action, dtype=xp.float64), -1.0, 1.0)
        engine, setpoint = self._engine(state, xp)
        if self.action == "direct":
            setpoint.delta_s = action[:, 0] * self.action_scale[0]
            setpoint.delta_r = action[:, 1] * self.action_scale[1]
        else:
            measured = engine.observation(self._time(state), state.y, state.hold)
            setpoint.psi_ref = measured.twd + math.pi * action[:, 0]
        y, hold, failed = self.stepper.period(engine, state.y, state.hold, state.failed, state.k)
        k = state.k + 1
        gust, shift = self.wind.advance(state.gust, state.shift, state.seed, k, xp)
        return state._replace(y=y, hold=hold, failed=failed, k=k, gust=gust, shift=shift)

    def _observations(self, state: EpisodeState, xp):
        """``(measured, exact, engine)`` at the episodes' times; in NumPy those of the last two states kept
        (a step's observation, reward and end read its two states four times)."""
        for seen, value in self._seen:
            if seen is state:
                return value
        engine, _ = self._engine(state, xp)
        t = self._time(state)
        exact = engine.observe(t, state.y)
        value = exact if engine.sensors is None else engine.observation(t, state.y, state.hold), exact, engine
        if xp is np:
            self._seen = ((state, value), *self._seen[:1])
        return value

    def observe(self, state: EpisodeState):
        """The observation ``(N, len(names))`` (float64), clipped to its bounds."""
        xp = namespace(state.y)
        o, _, engine = self._observations(state, xp)
        t = self._time(state)
        delta_s, delta_r = engine.angles(t, state.y, state.hold)
        values = dict(o._asdict(), delta_s=delta_s, delta_r=delta_r,
                      time_left=1.0 - xp.astype(state.k, xp.float64) / self.n_steps)
        columns = [wrap_angle(values[n]) if n in _ANGLES else values[n] for n in COMMON]
        out = xp.concat([xp.stack(columns, axis=1), self.task.observation(o, state.goal, t)], axis=1)
        return xp.clip(out, xp.asarray(self.low), xp.asarray(self.high))

    def reward(self, state: EpisodeState, new: EpisodeState):
        """The reward ``(N,)`` of the step from ``state`` to ``new`` (from the exact states)."""
        xp = namespace(state.y)
        before, after = self._observations(state, xp)[1], self._observations(new, xp)[1]
        return self.task.reward(before, after, state.goal, self._time(state))

    def terminal(self, state: EpisodeState):
        """``(N,)`` bool: the task's goal reached, or the state became non-finite."""
        xp = namespace(state.y)
        return state.failed | self.task.reached(self._observations(state, xp)[1], state.goal)

    def truncated(self, state: EpisodeState):
        """``(N,)`` bool: the episode's time is up."""
        return state.k >= self.n_steps

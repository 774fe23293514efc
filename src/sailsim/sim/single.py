"""One boat with a scipy integrator: :func:`simulate`.

The closed loop is :class:`sailsim.sim.core.Loop` with N = 1.  The integration runs segment by segment
between the sample instants (the controller's, the sensors') and the controller's breakpoints, so a step
never crosses a discontinuity of the commands or the measurements (the paper's variable-step setting,
section 5).  Wind and current are the scenario's models as continuous functions of time
(:mod:`sailsim.environment`).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import time

import numpy as np

from ..control import scenario_controller
from ..control.interface import Command, check_command, sample_grid
from ..environment import current_model, wind_series
from ..io import InputError, as_scenario
from ..models import get_model
from ..presets import complete_six_dof
from . import jax_single, watch
from .core import EVENTS, Loop, event_message
from .result import Result, trajectory_columns
from .straight import NAMESPACE, StraightLoop, compiled

__all__ = ["Run", "simulate", "output_times", "initial_plant_state"]

# the watch of every accepted RK45 step, through straight-line code
_H_RHO = compiled(lambda h, K, y_old, y_new: watch.h_rho(h, K, y_old, y_new, NAMESPACE))
_WATCH = compiled(lambda run, counts, t, h, tries, hr: watch.watch(counts, t, h, tries, hr, run, NAMESPACE))


def _solver_class(method: str):
    """scipy's solver of ``[solver] method`` (:data:`sailsim.scenario.SOLVER_METHODS`), ``scipy.integrate``
    imported at the first run that needs it (as :func:`sailsim.sim.watch.dopri5`)."""
    import scipy.integrate

    return getattr(scipy.integrate, method)


def output_times(t_final: float, output_dt: float) -> np.ndarray:
    """``0, dt, 2 dt, ...`` up to ``t_final`` (s); ``t_final`` itself when it is a multiple of ``dt``."""
    count = int(np.floor(t_final / output_dt * (1.0 + 1e-12)))
    return output_dt * np.arange(count + 1)


def initial_plant_state(model, initial: dict) -> np.ndarray:
    """The model's initial state from ``[initial]`` by column name, zero where missing."""
    return np.array([float(initial.get(name, 0.0)) for name in model.state_names])


class Run:
    """One boat's run advanced piece by piece with scipy: :func:`simulate` is ``Run(...).advance(t_final)``.

    Programs in the loop (a software-in-the-loop server, a learning environment) call :meth:`advance` to
    any time, read :attr:`observation` and may replace the controller's state (:meth:`replace_state`)
    in between; the sample instants (the controller's, the sensors') and breakpoints are fixed at the
    start, each call's end is one more cut.  ``scenario`` and ``controller`` as for :func:`simulate`.
    Attributes: ``t`` (s), ``y`` ``(1, m)``, ``hold`` (:class:`sailsim.sim.core.Hold`), ``rows`` so far,
    ``success`` and ``message``; ``straight``, what the NumPy path evaluates the loop with: its straight-line
    code (:class:`sailsim.sim.straight.StraightLoop`), or the loop itself (the same methods, the generic
    array code).
    """

    def __init__(self, scenario, controller=None):
        self.scenario = scenario = as_scenario(scenario)
        self.model = get_model(scenario.model)
        environment = scenario.environment
        boat = complete_six_dof(scenario.boat, environment)
        self.wind, self.current = (wind_series(scenario.wind, scenario.t_final),
                                   current_model(scenario.current))
        if controller is None:
            controller = scenario_controller(scenario.control, scenario.mission, boat, environment)
        # a wind or current constant in time goes to the loop as its array: split once, not sampled per call
        wind = self.wind(0.0) if scenario.wind.model == "constant" else self.wind
        current = self.current(0.0) if scenario.current.model == "constant" else self.current
        self.loop = loop = Loop(self.model, boat, environment, wind, current, controller,
                                actuators=scenario.actuators, sensors=scenario.sensors,
                                exact=scenario.forces == "exact")
        angles0 = None
        if loop.servo:  # servo angles start centred unless given
            angles0 = np.array([[scenario.initial.get("delta_s", 0.0), scenario.initial.get("delta_r", 0.0)]])
        self.y, self.hold = loop.start(initial_plant_state(self.model, scenario.initial)[None, :], angles0)
        t_final = scenario.t_final
        sensor_period = None if scenario.sensors is None else 1.0 / scenario.sensors.rate
        self.controller_times, self.sensor_times = (set(np.round(sample_grid(p, t_final), 12)) for p in
                                                    (controller.period, sensor_period))
        breaks = np.asarray(getattr(controller, "breakpoints", lambda _: [])(t_final), dtype=float)
        cuts = np.concatenate([sorted(self.controller_times | self.sensor_times), breaks])
        self.edges = np.unique(np.concatenate([[0.0, t_final], cuts[(cuts > 0) & (cuts < t_final)]]))
        self.times = output_times(t_final, scenario.output_dt)
        self.t, self.sampled_at, self.next_out = 0.0, 0.0, 0
        self.rows: list = []  # blocks of rows: (t (k,), states (k, n), angles (k, 2), outputs name -> (k,))
        self.success, self.message, self.event = True, "ok", ""
        self.steps, self.started = 0, time.monotonic()
        self.watched = watch.start()  # RK45's steps watched across segments (sailsim.sim.watch)
        solver = scenario.solver
        self.limits = (t_final, solver.max_steps, solver.max_step, solver.rtol)  # what the watch weighs
        self.requested_engine = scenario.solver.engine
        self.compiled = self._compile(scenario.solver.engine)
        # the NumPy path's derivative and rows: straight-line code, or the loop itself (same methods)
        self.straight = StraightLoop(loop) if self.compiled is None else loop
        engine = "numpy" if self.compiled is None else "jax"  # the resolved scenario says which engine ran
        self.scenario = dataclasses.replace(scenario,
                                            solver=dataclasses.replace(scenario.solver, engine=engine))

    def _compile(self, engine: str):
        """The compiled segments for ``engine`` ("jax", or "auto" where JAX is installed, the method RK45 and
        the controller traceable), or None for the NumPy path."""
        if engine == "numpy" or (engine == "auto" and (os.environ.get("SAILSIM_ENGINE") == "numpy"
                                                        or importlib.util.find_spec("jax") is None)):
            return None
        if self.scenario.solver.method != "RK45":
            if engine == "jax":
                raise InputError("<scenario>", "solver.engine", "jax", "'numpy' or 'auto' with method "
                                 f"{self.scenario.solver.method!r} (the JAX engine compiles RK45)")
            return None
        from .jax_single import CompiledSegments

        return CompiledSegments(self.loop, self.y, self.hold)

    @property
    def observation(self):
        """What the controller sees now (through the sensors when there are some)."""
        return self.loop.observation(self.t, self.y, self.hold)

    def replace_state(self, state) -> None:
        """Replace the controller's state (for a continuous-time controller, its ``z`` part)."""
        self.hold = self.hold._replace(state=state)

    def _record(self, t, state) -> None:
        plant, angles, outputs = self.straight.row(t, state[None, :], self.hold)
        self.rows.append((np.array([t]), plant, angles, outputs))

    def _advance_compiled(self, t_stop: float) -> None:
        """:meth:`advance` on the compiled engine: the segments up to ``t_stop`` in one call (the samples on
        the way and at ``t_stop``, its rows included), as the NumPy loop of :meth:`advance` takes them."""
        scenario = self.scenario
        segments, t, sampled_at = [], self.t, self.sampled_at
        while True:
            key = round(t, 12)
            due = t > 0.0 and sampled_at != t
            k = round(t * scenario.sensors.rate) if due and key in self.sensor_times else 0
            sampled_at = t
            t_end = t if t >= t_stop - 1e-12 else min(float(self.edges[np.searchsorted(self.edges, t + 1e-12,
                                                                                     side="right")]), t_stop)
            horizon = t_end + 1e-12 if t_end in (self.edges[-1], t) else t_end - 1e-12
            segments.append((t, t_end, horizon, due and key in self.sensor_times,
                             due and key in self.controller_times, k))
            if t_end == t:
                break
            t = t_end
        times = self.times[self.next_out:np.searchsorted(self.times, segments[-1][2], side="right")]
        settings = scenario.solver
        solver = (settings.rtol, settings.atol, settings.max_step, max(settings.max_steps - self.steps, 1),
                  scenario.t_final, settings.max_steps, self.steps)
        self.compiled.hold = self.hold
        try:
            y, t, status, rows, count, bad, steps, code, watched, verdict, h, hr = self.compiled(
                self.y, segments, times, solver, self.watched)
        except Exception as error:  # a controller that does not trace (NumPy-only code): the NumPy path
            if self.requested_engine == "jax" or not _is_tracing_error(error):
                raise
            self.compiled, self.straight = None, StraightLoop(self.loop)
            self.scenario = dataclasses.replace(scenario,
                                                solver=dataclasses.replace(scenario.solver, engine="numpy"))
            return
        self.hold = self.compiled.hold
        if status == jax_single.BAD_COMMAND:  # the rows at its sample instant hold the bad command: dropped
            count = int(np.searchsorted(times[:count], t - 1e-12, side="right"))
        if count:
            plant, angles, outputs = rows
            self.rows.append((times[:count], plant[:count], angles[:count],
                              {name: v[:count] for name, v in outputs.items()}))
            self.next_out += count
        if status == jax_single.BAD_COMMAND:
            check_command(Command(*(math.nan if b else 0.0 for b in bad)), self.loop.controller, t)
        if status == jax_single.TOO_SMALL:
            self.success, self.message = False, (f"solver failed at t = {t:.6g} s: Required step size is "
                                                 "less than spacing between numbers.")
        elif status == jax_single.NON_FINITE:
            self.success, self.message = False, f"the state became non-finite at t = {t:.6g} s"
        elif status == jax_single.EVENT:
            self.steps += steps
            self.success, self.event, self.message = (False, EVENTS[code],
                                                      event_message(code, t, y[0], self.loop))
        elif status == jax_single.WATCHED:
            self.steps += steps
            self.success, self.event = False, watch.EVENTS[verdict]
            self.message = watch.message(verdict, watched, t, self.steps, h, hr, self.limits)
        elif status == jax_single.BUDGET:
            self.steps = scenario.solver.max_steps
            self._check(t, y[0])  # says which budget
        else:
            self.t, self.y, self.sampled_at, self.steps = t, y, sampled_at, self.steps + steps
        self.watched = watched


    def advance(self, t_stop: float) -> bool:
        """Integrate up to ``t_stop`` (s, at most ``t_final``), sampling and recording on the way; returns
        ``success`` (False once the solver failed, the state became non-finite, an event or a budget ended
        the run, or the controller commanded a non-finite angle: the run stops there, its rows kept)."""
        try:
            return self._advance(t_stop)
        except InputError as error:  # raised while running: a controller's command not finite (check_command)
            self.success, self.event, self.message = False, "command", str(error)
            return False

    def _advance(self, t_stop: float) -> bool:
        scenario, loop = self.scenario, self.loop
        t_stop = min(t_stop, scenario.t_final)
        code = int(loop.event(np.asarray(self.y))[0])
        if code and self.success:  # the state is past a limit already (a start heeled past capsize, say)
            while self.next_out < len(self.times) and self.times[self.next_out] <= self.t + 1e-12:
                self._record(self.times[self.next_out], np.asarray(self.y)[0])
                self.next_out += 1
            self.success, self.event = False, EVENTS[code]
            self.message = event_message(code, self.t, np.asarray(self.y)[0], loop)
        if self.compiled is not None and self.success:
            self._advance_compiled(t_stop)
            if self.compiled is not None:
                return self.success
        scenario = self.scenario
        method = scenario.solver.method
        solver_class = _solver_class(method)
        while self.success:
            key = round(self.t, 12)
            due = self.t > 0.0 and self.sampled_at != self.t
            measure, sample = due and key in self.sensor_times, due and key in self.controller_times
            self.sampled_at = self.t
            done = self.t >= t_stop - 1e-12
            t_end = self.t if done else min(float(self.edges[np.searchsorted(self.edges, self.t + 1e-12,
                                                                              side="right")]), t_stop)
            # a row at t_end (but the last) is left to the next segment: after a sample's update, as the hold
            # is right-continuous (row 0 too)
            horizon = t_end + 1e-12 if t_end == self.edges[-1] else t_end - 1e-12
            if measure:
                self.hold = loop.measure(self.t, self.y, self.hold, round(self.t * scenario.sensors.rate))
            if sample:
                self.y, self.hold = self.straight.sample(self.t, self.y, self.hold)
            while self.next_out < len(self.times) and self.times[self.next_out] <= self.t + 1e-12:
                self._record(self.times[self.next_out], self.y[0])
                self.next_out += 1
            if done:
                return self.success

            def fun(t, state, hold=self.hold, straight=self.straight):
                return straight.derivative(t, state[None, :], hold)[0]

            # first try the whole segment (at most max_step): short segments between samples then cost one
            # step, not scipy's initial step selection and its small first step; a step too long is rejected
            solver = solver_class(fun, self.t, self.y[0], t_end, max_step=scenario.solver.max_step,
                                  rtol=scenario.solver.rtol, atol=scenario.solver.atol,
                                  first_step=min(scenario.solver.max_step, t_end - self.t))
            while solver.status == "running":
                evaluations = solver.nfev
                step_message = solver.step()
                # the steps tried, rejected ones too (as the compiled engine counts): RK45 evaluates 6 a try
                tried = (solver.nfev - evaluations) // 6 if method == "RK45" else 1
                self.steps += tried
                if solver.status == "failed":
                    self.success, self.message = False, (f"solver failed at t = {solver.t:.6g} s: "
                                                         f"{step_message}")
                    break
                if not np.all(np.isfinite(solver.y)):
                    self.success, self.message = False, f"the state became non-finite at t = {solver.t:.6g} s"
                    break
                due, until = self.next_out, min(solver.t + 1e-12, horizon)
                while due < len(self.times) and self.times[due] <= until:
                    due += 1
                if due > self.next_out:  # the step's rows, its dense output evaluated at them in one call
                    states = solver.dense_output()(self.times[self.next_out:due])
                    for k in range(due - self.next_out):
                        self._record(self.times[self.next_out + k], states[:, k])
                    self.next_out = due
                if not self._check(solver.t, solver.y, solver):
                    break
            if self.success:
                self.t, self.y = t_end, solver.y[None, :]
        return self.success

    def _check(self, t: float, state, solver=None) -> bool:
        """After a step to ``t`` (s) reaching ``state`` ``(m,)`` (by the scipy ``solver``, if given): False
        (the run ends, saying why) at a physical event, at a verdict of :func:`sailsim.sim.watch.watch` on
        an RK45 step, or once a budget is spent."""
        settings = self.scenario.solver
        code = int(self.loop.event(np.asarray(state)[None, :])[0])
        if code:
            self.success, self.event, self.message = (False, EVENTS[code],
                                                      event_message(code, t, state, self.loop))
            return False
        if isinstance(solver, watch.dopri5()):
            h = solver.h_previous
            hr = float(_H_RHO(h, solver.K, solver.y_old, solver.y))
            counts, verdict = _WATCH(self.limits, self.watched, t, h, self.steps, hr)
            self.watched = counts
            if verdict:
                self.success, self.event = False, watch.EVENTS[int(verdict)]
                self.message = watch.message(int(verdict), counts, t, self.steps, h, hr, self.limits)
                return False
        wall = time.monotonic() - self.started
        if self.steps < settings.max_steps and wall <= settings.max_wall_time:
            return True
        spent = (f"the step budget [solver] max_steps = {settings.max_steps} is spent"
                 if self.steps >= settings.max_steps
                 else f"the wall-clock budget [solver] max_wall_time = {settings.max_wall_time:g} s is spent")
        self.success, self.event = False, "budget"
        self.message = (f"stopped at t = {t:.6g} s after {self.steps} steps: {spent}; the problem may be "
                        f'stiff (try [solver] method = "LSODA" or "BDF") or the steps too small '
                        f"(max_step = {settings.max_step:g} s)")
        return False

    def result(self) -> Result:
        """The rows recorded so far as a :class:`Result`."""
        return _result(self.scenario, self.model, self.rows, self.wind, self.current, self.success,
                       self.message, self.event)


def simulate(scenario, controller=None) -> Result:
    """Simulate ``scenario`` and return its :class:`Result`.

    ``scenario``: a :class:`sailsim.scenario.Scenario`, a scenario table (a dict, as a file would hold it)
    or the path of a scenario file; each is checked as a file is (:func:`sailsim.io.as_scenario`: a bad
    field raises :class:`sailsim.io.InputError` naming it).  ``controller``: any controller of
    :mod:`sailsim.control.interface` (built for one boat), used instead of the scenario's ``[control]``
    and ``[mission]``; None: the scenario's.  Never raises on a solver failure: the result then has
    ``success = False``, a message saying why, and the rows computed before.
    """
    run = Run(scenario, controller)
    run.advance(run.scenario.t_final)
    return run.result()


def _result(scenario, model, rows, wind, current, success, message, event="") -> Result:
    """The :class:`Result` of blocks of rows ``(t, states, angles, outputs)``."""
    n = len(model.state_names)
    t = np.concatenate([block[0] for block in rows]) if rows else np.zeros(0)
    states = np.concatenate([block[1] for block in rows]) if rows else np.zeros((0, n))
    angles = np.concatenate([block[2] for block in rows]) if rows else np.zeros((0, 2))
    names = list(rows[0][3]) if rows else []
    outputs = {name: np.concatenate([np.asarray(block[3][name], dtype=float) for block in rows])
               for name in names}
    columns = trajectory_columns(model, t, states, angles, outputs, wind(t), current(t))
    return Result(columns=columns, success=success, message=message, scenario=scenario, event=event)


def _is_tracing_error(error: Exception) -> bool:
    """Whether ``error`` says that code could not be traced by JAX (NumPy-only code in a controller)."""
    import jax

    return isinstance(error, (jax.errors.JAXTypeError, jax.errors.JAXIndexError))

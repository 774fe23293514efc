"""Many boats at once: a fixed-step explicit Runge-Kutta engine, batch-first (:func:`simulate_batch`).

N boats are integrated together: the integrated state is ``(N, n)`` (plant states in the model's
order, then ``delta_s, delta_r`` with servo actuators) and every step calls the model's ``rhs``
unchanged, so the physics is the single-boat path's.  Anything per boat is an array with a leading
axis N, anything shared a scalar (or a ``(3,)`` vector): boat parameters (:func:`stack_boats`,
:func:`broadcast_boat`), wind and current, initial states, open-loop angles, controller gains.

Wind and current are arrays (constant in time) or functions ``f(t) -> (N, 3)`` or ``(3,)`` of the time
(s), such as :class:`sailsim.environment.WindSeries` and :class:`sailsim.environment.SinusoidalCurrent`:
each Runge-Kutta stage evaluates them at its own time (RK4: ``t``, ``t + dt/2``, ``t + dt``), the
diagnostics and means at the time of their step end.  A controller that needs them is given them
itself (:class:`sailsim.control.batched.BatchedHeadingController` evaluates functions at its sample time).

Controllers are sampled with a zero-order hold.  A controller is either

- a callable ``controller(t, state) -> (delta_s, delta_r)``: ``t`` in s, ``state`` the plant states
  ``(N, n)``, angles ``(N,)`` or scalars in rad (before saturation); or
- an object of the :class:`SampledController` protocol, whose explicit memory (integral states,
  filters) is carried by the engine: ``initial(state) -> memory`` and
  ``step(memory, t, state, dt) -> (memory, delta_s, delta_r)`` with ``dt`` the sample period.

It is called at ``t = 0, T, 2T, ...`` (``T = control_period``, a multiple of ``dt``) and its commands,
clipped to ``boat.limits``, are held until the next sample.  A boat whose state becomes non-finite
is marked failed and frozen at its last finite state; the others go on.

Memory: the engine keeps a few ``(N, n)`` arrays; the history ``(n_rows, N, n)`` is stored only when
``record_every`` asks for it.  Summaries (final state, means over a final window) are always there.
:func:`sailsim.sim.jax_backend.simulate_batch_jax` runs the same engine compiled with JAX.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np

from ..models import Inputs, Model, get_model
from ..models.actuators import saturate, servo_rate
from ..params import Boat, Environment
from ..physics.frames import namespace
from .diagnostics import diagnostics
from .result import Result

__all__ = ["METHODS", "SampledController", "BatchResult", "stack_dataclasses", "stack_boats", "broadcast_boat",
           "rk_step", "simulate_batch"]

#: Explicit Runge-Kutta schemes as Butcher tableaus ``(a rows, b)`` (autonomous: no ``c`` needed).
METHODS: dict[str, tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]] = {
    "euler": ((), (1.0,)),
    "rk2": (((0.5,),), (0.0, 1.0)),  # explicit midpoint
    "rk4": (((0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), (1 / 6, 1 / 3, 1 / 3, 1 / 6)),
}


class SampledController(Protocol):
    """A sampled controller with explicit memory (see the module docstring)."""

    def initial(self, state) -> Any:
        """Memory at ``t = 0`` for plant states ``(N, n)`` (any pytree of ``(N, ...)`` arrays, or None)."""

    def step(self, memory, t: float, state, dt: float) -> tuple[Any, Any, Any]:
        """``(memory, delta_s, delta_r)`` at sample time ``t`` (s) for plant states ``(N, n)``; rad."""


class _Callable:
    """A memoryless ``controller(t, state) -> (delta_s, delta_r)`` as a :class:`SampledController`."""

    def __init__(self, function: Callable):
        self.function = function

    def initial(self, state):
        return None

    def step(self, memory, t, state, dt):
        return (None, *self.function(t, state))


class _OpenLoop:
    """Held angles, shared or per boat (rad)."""

    def __init__(self, delta_s, delta_r):
        self.delta_s, self.delta_r = delta_s, delta_r

    def initial(self, state):
        return None

    def step(self, memory, t, state, dt):
        return None, self.delta_s, self.delta_r


@dataclass(frozen=True)
class BatchResult:
    """What :func:`simulate_batch` returns; N boats, ``n`` plant states, SI units and rad.

    - ``state_names``: the model's plant states, the columns of ``final`` and ``states``;
    - ``t`` ``(n_rows,)``, ``states`` ``(n_rows, N, n)``, ``delta_s``/``delta_r`` ``(n_rows, N)``: every
      ``record_every``-th step (``t = 0`` included), empty (zero rows) when no history was asked for;
      the angles of a row are those applied from its time on (at ``t_final``: the last ones held);
    - ``final`` ``(N, n)``: state at ``t_final`` (a failed boat: its last finite state);
      ``final_delta_s``/``final_delta_r`` ``(N,)``: the angles then;
    - ``means``: column name -> ``(N,)``, each the mean over the final window (NaN for failed boats);
    - ``success`` ``(N,)`` bool; ``t_failed`` ``(N,)``: time of the step that gave a non-finite state
      (NaN for boats that succeeded);
    - ``wind``, ``current``: the inertial velocities used, ``(3,)`` or ``(N, 3)`` (m/s), or the functions
      of ``t`` given (:meth:`wind_at`, :meth:`current_at` evaluate either).
    """

    model: Model
    t: np.ndarray
    states: np.ndarray
    delta_s: np.ndarray
    delta_r: np.ndarray
    final: np.ndarray
    final_delta_s: np.ndarray
    final_delta_r: np.ndarray
    means: dict[str, np.ndarray]
    success: np.ndarray
    t_failed: np.ndarray
    wind: np.ndarray
    current: np.ndarray

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.model.state_names

    def __len__(self) -> int:
        return self.final.shape[0]

    def wind_at(self, t) -> np.ndarray:
        """The true wind ``(N, 3)`` (m/s) at the time ``t`` (s)."""
        return np.broadcast_to(np.asarray(_at(self.wind, float(t)), dtype=float), (len(self), 3))

    def current_at(self, t) -> np.ndarray:
        """The current ``(N, 3)`` (m/s) at the time ``t`` (s)."""
        return np.broadcast_to(np.asarray(_at(self.current, float(t)), dtype=float), (len(self), 3))

    def trajectory(self, i: int) -> Result:
        """Boat ``i``'s recorded rows as a :class:`Result` (with the diagnostic columns), for CSV output."""
        names = self.state_names
        columns = {"t": self.t, **{name: self.states[:, i, k] for k, name in enumerate(names)},
                   "delta_s": self.delta_s[:, i], "delta_r": self.delta_r[:, i]}
        wind, current = (np.array([velocity(t)[i] for t in self.t]).reshape(-1, 3) if callable(x)
                         else np.broadcast_to(x, (len(self), 3))[i]
                         for x, velocity in ((self.wind, self.wind_at), (self.current, self.current_at)))
        columns.update(diagnostics(self.model, self.states[:, i, :], wind, current))
        ok = bool(self.success[i])
        message = "ok" if ok else f"the state became non-finite at t = {self.t_failed[i]:.6g} s"
        return Result(columns=columns, success=ok, message=message)


def _replace_fields(obj, values: dict[str, Any], prefix: str):
    """``obj`` with the dotted fields of ``values`` replaced (nested dataclasses), names checked."""
    names = {f.name for f in dataclasses.fields(obj)}
    changes: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if head not in names:
            raise KeyError(f"{type(obj).__name__} has no field {prefix + head!r}")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            changes[head] = value
    for head, sub in nested.items():
        changes[head] = _replace_fields(getattr(obj, head), sub, prefix + head + ".")
    return dataclasses.replace(obj, **changes)


def stack_dataclasses(objs, _path: str = ""):
    """One batched dataclass from N of one type (boats, environments, actuators, controllers' settings).

    Nested dataclasses are stacked field by field; a field equal in all keeps its value (a float stays a
    float); one that differs becomes an ``(N,)`` array (numbers), an ``(N, k)`` array (tuples of ``k``
    numbers) or the tuple of the N strings.  Values that do not stack (None in some only, a string in
    some and a number in others) raise ValueError naming the field.
    """
    objs = list(objs)
    changes = {}
    for f in dataclasses.fields(objs[0]):
        values = [getattr(o, f.name) for o in objs]
        if all(dataclasses.is_dataclass(v) for v in values):
            changes[f.name] = stack_dataclasses(values, f"{_path}{f.name}.")
        elif all(v == values[0] for v in values):
            continue
        elif all(isinstance(v, str) for v in values):
            changes[f.name] = tuple(values)
        else:
            try:
                changes[f.name] = np.asarray(values, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"field {_path + f.name!r} does not stack: values such as {values[0]!r} and "
                                 f"{next(v for v in values if v != values[0])!r}") from None
    return dataclasses.replace(objs[0], **changes)


def stack_boats(boats) -> Boat:
    """One batched :class:`Boat` from N boats (:func:`stack_dataclasses`): a number that differs between
    them becomes an ``(N,)`` array, a per-axis triple an ``(N, 3)`` array, differing names their tuple.
    ``None`` fields (6-DOF extras) must be None in every boat or in none."""
    return stack_dataclasses(boats)


def broadcast_boat(boat: Boat, values: dict[str, Any]) -> Boat:
    """``boat`` with some fields per boat: ``values`` maps dotted names (``"sail.area"``,
    ``"hull.resistance_linear"``) to arrays ``(N,)`` (``(N, 3)`` for per-axis triples), in the field's unit.

    >>> boat = broadcast_boat(DEFAULT_BOAT, {"sail.area": [0.4, 0.6], "hull.m": [15.0, 16.0]})  # doctest: +SKIP
    """
    sizes = set()
    arrays = {}
    for key, value in values.items():
        array = np.asarray(value, dtype=float)
        if array.ndim not in (1, 2) or (array.ndim == 2 and array.shape[1] != 3):
            raise ValueError(f"field {key!r}: expected an (N,) or (N, 3) array, got shape {array.shape}")
        sizes.add(array.shape[0])
        arrays[key] = array
    if len(sizes) > 1:
        raise ValueError(f"per-boat fields have different lengths {sorted(sizes)}")
    return _replace_fields(boat, arrays, "")


def rk_step(f: Callable, y, dt: float, method: str = "rk4", t=None):
    """One explicit Runge-Kutta step of ``y_dot = f(y)`` with the tableau ``METHODS[method]``; with a
    start time ``t`` (s), of ``y_dot = f(s, y)``, each stage at its time ``s = t + c_i dt``
    (``c_i`` the sum of its row)."""
    a, b = METHODS[method]
    call = (lambda c, z: f(z)) if t is None else (lambda c, z: f(t + c * dt, z))
    k = [call(0.0, y)]
    for row in a:
        k.append(call(sum(row), y + dt * sum(c * ki for c, ki in zip(row, k) if c)))
    return y + dt * sum(w * ki for w, ki in zip(b, k) if w)


def _at(velocity, t):
    """A wind or current at ``t`` (s): the array itself, or the function's value."""
    return velocity(t) if callable(velocity) else velocity


def _multiple(value: float, dt: float, name: str) -> int:
    count = round(value / dt)
    if count < 1 or abs(count * dt - value) > 1e-9 * max(value, dt):
        raise ValueError(f"{name} = {value!r} s must be a positive multiple of dt = {dt!r} s")
    return count


class _Engine:
    """The checked options of one batched run and its pure, namespace-generic pieces, shared by the
    NumPy loop of :func:`simulate_batch` and the compiled loop of :mod:`sailsim.sim.jax_backend`."""

    def __init__(self, model, boat, state0, *, t_final, dt, method, environment, wind, current, delta_s,
                 delta_r, controller, control_period, actuators, exact, record_every, mean_window, mean_columns):
        self.model = get_model(model) if isinstance(model, str) else model
        self.n = n = len(self.model.state_names)
        self.servo = actuators is not None and actuators.kind == "servo"
        shape = np.shape(state0)
        if len(shape) != 2 or shape[1] not in ((n, n + 2) if self.servo else (n,)):
            raise ValueError(f"state0 must be (N, {n}) for the {self.model.name} model"
                             f"{f' (or (N, {n + 2}) with the servo angles)' if self.servo else ''}, got shape {shape}")
        if method not in METHODS:
            raise ValueError(f"method {method!r}: expected one of {', '.join(METHODS)}")
        self.count, self.dt, self.method = shape[0], dt, method
        self.n_steps = _multiple(t_final, dt, "t_final")
        self.every = _multiple(control_period if control_period is not None else dt, dt, "control_period")
        self.mean_columns = tuple(mean_columns)
        self.n_mean = _multiple(mean_window, dt, "mean_window") if self.mean_columns else 0
        if self.n_mean > self.n_steps:
            raise ValueError(f"mean_window = {mean_window!r} s is longer than t_final = {t_final!r} s")
        self.record_every = record_every
        self.n_rows = self.n_steps // record_every + 1 if record_every else 0
        self.boat, self.environment, self.actuators, self.exact = boat, environment, actuators, exact
        self.wind, self.current = (v if callable(v) else np.asarray(v, dtype=float) for v in (wind, current))
        if controller is None:
            controller = _OpenLoop(delta_s, delta_r)
        elif not hasattr(controller, "step"):
            controller = _Callable(controller)
        self.controller = controller

    def commands(self, memory, t, plant):
        """Sample the controller: ``(memory, delta_s, delta_r)``, angles ``(N,)`` clipped to the limits."""
        xp = namespace(plant)
        memory, cmd_s, cmd_r = self.controller.step(memory, t, plant, self.every * self.dt)
        limits = self.boat.limits
        return (memory, xp.broadcast_to(xp.asarray(saturate(cmd_s, limits.delta_s_max), dtype=xp.float64), (self.count,)),
                xp.broadcast_to(xp.asarray(saturate(cmd_r, limits.delta_r_max), dtype=xp.float64), (self.count,)))

    def start(self, state0):
        """``(y, memory, delta_s, delta_r)`` at ``t = 0``; servo angles start at the commands if not given."""
        xp = namespace(state0)
        plant = state0[:, :self.n]
        memory, cmd_s, cmd_r = self.commands(self.controller.initial(plant), 0.0, plant)
        if self.servo and state0.shape[1] == self.n:
            state0 = xp.concat([state0, cmd_s[:, None], cmd_r[:, None]], axis=1)
        return state0, memory, cmd_s, cmd_r

    def angles(self, y, cmd_s, cmd_r):
        """Actual sail and rudder angles ``(N,)`` (rad): the servo states or the held commands."""
        return (y[:, self.n], y[:, self.n + 1]) if self.servo else (cmd_s, cmd_r)

    def derivative(self, t, y, cmd_s, cmd_r):
        """``y_dot`` of the integrated state ``(N, n)`` (``(N, n + 2)`` with servos) at the time ``t`` (s)."""
        n, act, boat = self.n, self.actuators, self.boat
        wind, current = _at(self.wind, t), _at(self.current, t)
        if not self.servo:
            return self.model.rhs(y, Inputs(cmd_s, cmd_r), boat, self.environment, wind, current, self.exact)
        xp = namespace(y)
        rate_s = servo_rate(y[:, n], cmd_s, act.sail_time_constant, act.sail_rate_max)
        rate_r = servo_rate(y[:, n + 1], cmd_r, act.rudder_time_constant, act.rudder_rate_max)
        plant_dot = self.model.rhs(y[:, :n], Inputs(y[:, n], y[:, n + 1], rate_s, rate_r), boat,
                                   self.environment, wind, current, self.exact)
        return xp.concat([plant_dot, rate_s[:, None], rate_r[:, None]], axis=1)

    def advance(self, y, failed, t_failed, cmd_s, cmd_r, t_new):
        """One step to ``t_new``; a boat whose new state is not finite fails and keeps its old state."""
        xp = namespace(y)
        new = rk_step(lambda s, z: self.derivative(s, z, cmd_s, cmd_r), y, self.dt, self.method, t_new - self.dt)
        bad = ~xp.all(xp.isfinite(new), axis=1) & ~failed
        failed = failed | bad
        return xp.where(failed[:, None], y, new), failed, xp.where(bad, t_new, t_failed)

    def row(self, y, cmd_s, cmd_r):
        """A history row ``(N, n + 2)``: plant states, then the actual angles."""
        xp = namespace(y)
        return xp.concat([y[:, :self.n], xp.stack(self.angles(y, cmd_s, cmd_r), axis=1)], axis=1)

    def summands(self, t, y, cmd_s, cmd_r):
        """The values of ``mean_columns`` at one step end ``t`` (s), a tuple of ``(N,)``."""
        names, plant = self.model.state_names, y[:, :self.n]
        extra = (diagnostics(self.model, plant, _at(self.wind, t), _at(self.current, t))
                 if set(self.mean_columns) - set(names) else {})
        extra["delta_s"], extra["delta_r"] = self.angles(y, cmd_s, cmd_r)
        return tuple(plant[:, names.index(c)] if c in names else extra[c] for c in self.mean_columns)

    def result(self, history, final, final_angles, sums, failed, t_failed) -> BatchResult:
        """The :class:`BatchResult` from the loop's NumPy arrays."""
        n = self.n
        means = {c: np.where(failed, math.nan, total / max(self.n_mean, 1)) for c, total in zip(self.mean_columns, sums)}
        return BatchResult(model=self.model, t=self.dt * (self.record_every or 1) * np.arange(self.n_rows),
                           states=history[:, :, :n], delta_s=history[:, :, n], delta_r=history[:, :, n + 1],
                           final=final[:, :n], final_delta_s=final_angles[0], final_delta_r=final_angles[1],
                           means=means, success=~failed, t_failed=t_failed, wind=self.wind, current=self.current)


def simulate_batch(model, boat: Boat, state0, *, t_final: float, dt: float = 0.05, method: str = "rk4",
                   environment: Environment = Environment(), wind=(0.0, 0.0, 0.0), current=(0.0, 0.0, 0.0),
                   delta_s=0.0, delta_r=0.0, controller=None, control_period: float | None = None,
                   actuators=None, exact: bool = True, record_every: int | None = None,
                   mean_window: float = 0.0, mean_columns=()) -> BatchResult:
    """Integrate N boats from ``state0`` to ``t_final`` with fixed steps ``dt`` (s).

    - ``model``: ``"3dof"``, ``"4dof"``, ``"6dof"`` or a :class:`Model`; ``boat``: a :class:`Boat`
      whose fields are scalars or ``(N,)`` arrays (``(N, 3)`` for triples);
    - ``state0``: ``(N, n)`` plant states in ``model.state_names`` order (with servo actuators it may
      carry ``delta_s, delta_r`` as two more columns; else they start at the first commands);
    - ``method``: a key of :data:`METHODS`; ``t_final`` must be a multiple of ``dt``;
    - ``wind``, ``current``: inertial velocities (m/s), ``(3,)`` shared or ``(N, 3)``
      (:func:`sailsim.physics.frames.wind_velocity` turns speed and direction into one), or functions
      of ``t`` (s) returning them (:mod:`sailsim.environment`), evaluated at every stage time;
    - ``delta_s``, ``delta_r``: held angles (rad), scalars or ``(N,)``, used when ``controller`` is None;
    - ``controller``: a callable or a :class:`SampledController`, sampled every ``control_period``
      (default ``dt``; a multiple of ``dt``);
    - ``actuators``: None or a :class:`sailsim.scenario.Actuators` (``kind = "servo"`` adds the angle
      states, first-order lag with rate limit, as in the single-boat path);
    - ``exact``: the exact foil force (1) or the simplified (12)-(13);
    - ``record_every``: store every k-th step (None: no history);
    - ``mean_window`` (s, a multiple of ``dt``) and ``mean_columns``: means of these columns (state
      names, ``delta_s``, ``delta_r`` or the diagnostics ``speed``, ``leeway``, ``aws``, ``awa``,
      ``tws``, ``twa``) over the values at the last ``mean_window / dt`` step ends, ``t_final`` included.
    """
    engine = _Engine(model, boat, state0, t_final=t_final, dt=dt, method=method, environment=environment,
                     wind=wind, current=current, delta_s=delta_s, delta_r=delta_r, controller=controller,
                     control_period=control_period, actuators=actuators, exact=exact, record_every=record_every,
                     mean_window=mean_window, mean_columns=mean_columns)
    count, n_steps, every = engine.count, engine.n_steps, engine.every
    y, memory, cmd_s, cmd_r = engine.start(np.array(state0, dtype=float))
    history = np.empty((engine.n_rows, count, engine.n + 2))
    sums = [np.zeros(count) for _ in engine.mean_columns]
    failed, t_failed = np.zeros(count, dtype=bool), np.full(count, math.nan)
    if engine.n_rows:
        history[0] = engine.row(y, cmd_s, cmd_r)
    with np.errstate(all="ignore"):
        for step in range(1, n_steps + 1):
            y, failed, t_failed = engine.advance(y, failed, t_failed, cmd_s, cmd_r, step * dt)
            if step % every == 0 and step < n_steps:
                memory, cmd_s, cmd_r = engine.commands(memory, step * dt, y[:, :engine.n])
            if record_every and step % record_every == 0:
                history[step // record_every] = engine.row(y, cmd_s, cmd_r)
            if step > n_steps - engine.n_mean:
                sums = [total + value for total, value in zip(sums, engine.summands(step * dt, y, cmd_s, cmd_r))]
    final_angles = tuple(np.array(a, dtype=float) for a in engine.angles(y, cmd_s, cmd_r))
    return engine.result(history, y, final_angles, sums, failed, t_failed)

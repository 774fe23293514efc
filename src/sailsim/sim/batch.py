"""Many boats at once: a fixed-step explicit Runge-Kutta engine, batch-first (:func:`simulate_batch`).

N boats are integrated together: the integrated state is ``(N, n)`` (plant states in the model's
order, then ``delta_s, delta_r`` with servo actuators) and every step calls the model's ``rhs``
unchanged, so the physics is the single-boat path's.  Anything per boat is an array with a leading
axis N, anything shared a scalar (or a ``(3,)`` vector): boat parameters (:func:`stack_boats`,
:func:`broadcast_boat`), wind and current, initial states, open-loop angles, controller gains.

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
from .diagnostics import diagnostics
from .result import Result

__all__ = ["METHODS", "SampledController", "BatchResult", "stack_boats", "broadcast_boat", "rk_step",
           "simulate_batch"]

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
    - ``final`` ``(N, n)``: state at ``t_final`` (a failed boat: its last finite state);
      ``final_delta_s``/``final_delta_r`` ``(N,)``: the angles then;
    - ``means``: column name -> ``(N,)``, each the mean over the final window (NaN for failed boats);
    - ``success`` ``(N,)`` bool; ``t_failed`` ``(N,)``: time of the step that gave a non-finite state
      (NaN for boats that succeeded);
    - ``wind``, ``current``: the inertial velocities used, ``(3,)`` or ``(N, 3)`` (m/s).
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

    def trajectory(self, i: int) -> Result:
        """Boat ``i``'s recorded rows as a :class:`Result` (with the diagnostic columns), for CSV output."""
        names = self.state_names
        columns = {"t": self.t, **{name: self.states[:, i, k] for k, name in enumerate(names)},
                   "delta_s": self.delta_s[:, i], "delta_r": self.delta_r[:, i]}
        wind, current = (np.broadcast_to(x, (len(self), 3))[i] for x in (self.wind, self.current))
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


def stack_boats(boats) -> Boat:
    """One batched :class:`Boat` from N boats: each number field becomes an ``(N,)`` array, each
    per-axis triple an ``(N, 3)`` array, ``name`` the tuple of names.  ``None`` fields (6-DOF
    extras) must be None in every boat or in none."""
    boats = list(boats)

    def stack(objs, path):
        first = objs[0]
        changes = {}
        for f in dataclasses.fields(first):
            values = [getattr(o, f.name) for o in objs]
            if dataclasses.is_dataclass(values[0]):
                changes[f.name] = stack(values, path + f.name + ".")
            elif all(v is None for v in values):
                continue
            elif any(v is None for v in values):
                raise ValueError(f"field {path + f.name!r} is None in some boats only: complete them first")
            elif f.name == "name":
                changes[f.name] = tuple(values)
            else:
                changes[f.name] = np.asarray(values, dtype=float)
        return dataclasses.replace(first, **changes)

    return stack(boats, "")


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


def rk_step(f: Callable, y, dt: float, method: str = "rk4"):
    """One explicit Runge-Kutta step of ``y_dot = f(y)`` with the tableau ``METHODS[method]``."""
    a, b = METHODS[method]
    k = [f(y)]
    for row in a:
        k.append(f(y + dt * sum(c * ki for c, ki in zip(row, k) if c)))
    return y + dt * sum(w * ki for w, ki in zip(b, k) if w)


def _multiple(value: float, dt: float, name: str) -> int:
    count = round(value / dt)
    if count < 1 or abs(count * dt - value) > 1e-9 * max(value, dt):
        raise ValueError(f"{name} = {value!r} s must be a positive multiple of dt = {dt!r} s")
    return count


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
      (:func:`sailsim.physics.frames.wind_velocity` turns speed and direction into one);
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
    model = get_model(model) if isinstance(model, str) else model
    n = len(model.state_names)
    servo = actuators is not None and actuators.kind == "servo"
    y = np.array(state0, dtype=float)
    if y.ndim != 2 or y.shape[1] not in ((n, n + 2) if servo else (n,)):
        raise ValueError(f"state0 must be (N, {n}) for the {model.name} model"
                         f"{f' (or (N, {n + 2}) with the servo angles)' if servo else ''}, got shape {y.shape}")
    count = y.shape[0]
    if method not in METHODS:
        raise ValueError(f"method {method!r}: expected one of {', '.join(METHODS)}")
    n_steps = _multiple(t_final, dt, "t_final")
    every = _multiple(control_period if control_period is not None else dt, dt, "control_period")
    n_mean = _multiple(mean_window, dt, "mean_window") if mean_columns else 0
    if n_mean > n_steps:
        raise ValueError(f"mean_window = {mean_window!r} s is longer than t_final = {t_final!r} s")
    wind, current = np.asarray(wind, dtype=float), np.asarray(current, dtype=float)
    limits = boat.limits

    if controller is None:
        controller = _OpenLoop(delta_s, delta_r)
    elif not hasattr(controller, "step"):
        controller = _Callable(controller)
    period = every * dt

    def commands(memory, t, plant):
        memory, cmd_s, cmd_r = controller.step(memory, t, plant, period)
        return (memory, np.broadcast_to(saturate(cmd_s, limits.delta_s_max), (count,)),
                np.broadcast_to(saturate(cmd_r, limits.delta_r_max), (count,)))

    memory, cmd_s, cmd_r = commands(controller.initial(y[:, :n]), 0.0, y[:, :n])
    if servo and y.shape[1] == n:
        y = np.concatenate([y, cmd_s[:, None], cmd_r[:, None]], axis=1)

    def angles(y):
        return (y[:, n], y[:, n + 1]) if servo else (cmd_s, cmd_r)

    def f(y):
        if not servo:
            return model.rhs(y, Inputs(cmd_s, cmd_r), boat, environment, wind, current, exact)
        rate_s = servo_rate(y[:, n], cmd_s, actuators.sail_time_constant, actuators.sail_rate_max)
        rate_r = servo_rate(y[:, n + 1], cmd_r, actuators.rudder_time_constant, actuators.rudder_rate_max)
        plant_dot = model.rhs(y[:, :n], Inputs(y[:, n], y[:, n + 1], rate_s, rate_r), boat, environment,
                              wind, current, exact)
        return np.concatenate([plant_dot, rate_s[:, None], rate_r[:, None]], axis=1)

    n_rows = n_steps // record_every + 1 if record_every else 0
    history = np.empty((n_rows, count, n + 2))
    sums = {name: np.zeros(count) for name in mean_columns}
    failed = np.zeros(count, dtype=bool)
    t_failed = np.full(count, math.nan)

    def record(row, y):
        history[row, :, :n] = y[:, :n]
        history[row, :, n], history[row, :, n + 1] = angles(y)

    def accumulate(y):
        plant = y[:, :n]
        extra = diagnostics(model, plant, wind, current) if set(mean_columns) - set(model.state_names) else {}
        extra["delta_s"], extra["delta_r"] = angles(y)
        for name in mean_columns:
            sums[name] += plant[:, model.state_names.index(name)] if name in model.state_names else extra[name]

    if n_rows:
        record(0, y)
    with np.errstate(all="ignore"):
        for step in range(1, n_steps + 1):
            new = rk_step(f, y, dt, method)
            bad = ~np.isfinite(new).all(axis=1) & ~failed
            t_failed[bad] = step * dt
            failed |= bad
            y = np.where(failed[:, None], y, new)
            if step % every == 0 and step < n_steps:
                memory, cmd_s, cmd_r = commands(memory, step * dt, y[:, :n])
            if record_every and step % record_every == 0:
                record(step // record_every, y)
            if step > n_steps - n_mean:
                accumulate(y)

    final_s, final_r = angles(y)
    means = {name: np.where(failed, math.nan, total / max(n_mean, 1)) for name, total in sums.items()}
    return BatchResult(model=model, t=dt * record_every * np.arange(n_rows) if n_rows else np.zeros(0),
                       states=history[:, :, :n], delta_s=history[:, :, n], delta_r=history[:, :, n + 1],
                       final=y[:, :n].copy(), final_delta_s=np.array(final_s, dtype=float),
                       final_delta_r=np.array(final_r, dtype=float), means=means, success=~failed,
                       t_failed=t_failed, wind=wind, current=current)

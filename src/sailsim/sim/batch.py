"""Many boats at once: a fixed-step explicit Runge-Kutta engine, batch-first (:func:`simulate_batch`).

N boats are integrated together through the closed loop of :class:`sailsim.sim.core.Loop` (the model's
``rhs`` unchanged, actuators, sensors, the controller), the same pieces as the single-boat path.  Anything
per boat is an array with a leading axis N, anything shared a scalar (or a ``(3,)`` vector): boat
parameters (:func:`stack_boats`, :func:`broadcast_boat`), wind and current, initial states, controller
settings.

Wind and current are arrays (constant in time) or functions ``f(t) -> (N, 3)`` or ``(3,)`` of the time
(s), such as :class:`sailsim.environment.WindSeries` and :class:`sailsim.environment.SinusoidalCurrent`:
each Runge-Kutta stage evaluates them at its own time (RK4: ``t``, ``t + dt/2``, ``t + dt``), the
diagnostics and means at the time of their step end.

The controller is any controller of :mod:`sailsim.control.interface`, built for the N boats: sampled at
``t = 0, T, 2T, ...`` (``T`` its ``period``, a multiple of ``dt``) with a zero-order hold, or, in its
continuous-time form, its state integrated by the same Runge-Kutta stages as the plant and its command
evaluated at every stage.  The sensors' updates (a period that is a multiple of ``dt`` too) come first at
a shared instant.  A boat whose state becomes non-finite is marked failed and frozen at its last finite
state; the others go on.

In NumPy, one boat's derivative runs through straight-line code of floats (:mod:`sailsim.sim.straight`)
and N boats' derivative and samples through straight-line NumPy code on their columns
(:mod:`sailsim.sim.columns`): the generic code's operations without its Python, the same numbers.

Memory: the engine keeps a few ``(N, m)`` arrays; the history ``(n_rows, N, n)`` is stored only when
``record_every`` asks for it.  On glibc it asks malloc to keep the memory of its temporaries between stages
(:func:`sailsim.sim.heap.keep_freed_memory`).  Summaries (final state and controller outputs, means over a
final window) are always there.  :func:`sailsim.sim.jax_backend.simulate_batch_jax` runs the same engine
compiled with JAX.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.open_loop import OpenLoop
from ..models import Model
from ..params import Boat, Environment
from ..physics.frames import namespace
from .columns import ColumnsLoop
from .core import Loop, at, flow_at
from .diagnostics import DIAGNOSTICS, diagnostics
from .heap import keep_freed_memory
from .result import Result, trajectory_columns
from .straight import StraightLoop

__all__ = ["METHODS", "BatchResult", "stack_dataclasses", "stack_boats", "broadcast_boat", "rk_step",
           "simulate_batch"]

#: Explicit Runge-Kutta schemes as Butcher tableaus ``(a rows, b)`` (the nodes ``c`` are the rows' sums).
METHODS: dict[str, tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]] = {
    "euler": ((), (1.0,)),
    "rk2": (((0.5,),), (0.0, 1.0)),  # explicit midpoint
    "rk4": (((0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), (1 / 6, 1 / 3, 1 / 3, 1 / 6)),
}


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
    - ``outputs``: the controller's extra columns, name -> ``(n_rows, N)`` (history) and
      ``final_outputs``: name -> ``(N,)`` at ``t_final``;
    - ``success`` ``(N,)`` bool; ``t_failed`` ``(N,)``: time of the step that gave a non-finite state, or
      of the sample whose command was not finite (NaN for boats that succeeded); ``bad_command``
      ``(N, 2)``: the time (s) of each angle's first non-finite command (NaN: none), the boat then failed
      and frozen as at a non-finite state, the other boats going on;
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
    outputs: dict[str, np.ndarray]
    final_outputs: dict[str, np.ndarray]
    success: np.ndarray
    t_failed: np.ndarray
    bad_command: np.ndarray
    wind: np.ndarray
    current: np.ndarray

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.model.state_names

    def __len__(self) -> int:
        return self.final.shape[0]

    def wind_at(self, t) -> np.ndarray:
        """The true wind ``(N, 3)`` (m/s) at the time ``t`` (s)."""
        return np.broadcast_to(np.asarray(at(self.wind, float(t)), dtype=float), (len(self), 3))

    def current_at(self, t) -> np.ndarray:
        """The current ``(N, 3)`` (m/s) at the time ``t`` (s)."""
        return np.broadcast_to(np.asarray(at(self.current, float(t)), dtype=float), (len(self), 3))

    def trajectory(self, i: int) -> Result:
        """Boat ``i``'s recorded rows as a :class:`Result` (with the diagnostic columns), for CSV output."""
        wind, current = (np.array([velocity(t)[i] for t in self.t]).reshape(-1, 3) if callable(x)
                         else np.broadcast_to(x, (len(self), 3))[i]
                         for x, velocity in ((self.wind, self.wind_at), (self.current, self.current_at)))
        angles = np.stack([self.delta_s[:, i], self.delta_r[:, i]], axis=1)
        columns = trajectory_columns(self.model, self.t, self.states[:, i, :], angles,
                                     {name: values[:, i] for name, values in self.outputs.items()},
                                     wind, current)
        ok = bool(self.success[i])
        message = "ok" if ok else f"the state became non-finite at t = {self.t_failed[i]:.6g} s"
        commanded = not np.all(np.isnan(self.bad_command[i]))
        if commanded:
            angle = int(np.nanargmin(self.bad_command[i]))
            message = (f"the controller's command.{('delta_s', 'delta_r')[angle]} was not finite at "
                       f"t = {self.bad_command[i, angle]:.6g} s")
        return Result(columns=columns, success=ok, message=message, event="command" if commanded else "")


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
    if all(o is objs[0] for o in objs):  # one object (the scenarios of a sweep share what it does not sweep)
        return objs[0]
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

    >>> boat = broadcast_boat(DEFAULT_BOAT, {"sail.area": [0.4, 0.6],
    ...                                      "hull.m": [15.0, 16.0]})  # doctest: +SKIP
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


def rk_step(f: Callable, t: float, y, dt: float, method: str = "rk4"):
    """One explicit Runge-Kutta step of ``y_dot = f(s, y)`` from the time ``t`` (s) with the tableau
    ``METHODS[method]``, each stage at its time ``s = t + c_i dt`` (``c_i`` the sum of its row).

    Under JAX, a tableau whose stages each step from the one before (one nonzero weight in each row, its
    last: those of ``METHODS``) runs its stages in one ``lax.fori_loop``: the derivative is traced once,
    not once a stage (RK4's program to compile a third smaller), the same operations on the same numbers
    (the first stage's state is ``y + 0``: a zero's sign aside)."""
    a, b = METHODS[method]
    if namespace(y).__name__.startswith("jax") and all(not any(row[:-1]) for row in a):
        return _chained_stages(f, t, y, dt, a, b)
    k = [f(t, y)]
    for row in a:
        k.append(f(t + sum(row) * dt, y + _increment(dt, row, k)))
    return y + _increment(dt, b, k)


#: The name scope of :func:`_chained_stages`'s loop (the batched JAX engine's vectorised program unrolls it).
STAGES_SCOPE = "runge_kutta_stages"


def _chained_stages(f: Callable, t, y, dt: float, a, b):
    """:func:`rk_step` of a chained tableau in ``lax.fori_loop``: stage ``i`` from ``y + (dt a_i,i-1) k_i-1``
    (the first from ``y + 0``), the sum of ``(dt b_i) k_i`` kept from the first stage on (``0 +`` the first
    term); the state, stages and sum carried as columns ``(N,)``, which the batched JAX engine's
    vectorised program keeps unstacked (:func:`sailsim.sim.jax_backend._vectorised`)."""
    import jax
    import jax.numpy as jnp
    from jax import lax

    offsets = jnp.asarray([0.0] + [sum(row) * dt for row in a])  # c_i dt (s)
    steps = jnp.asarray([0.0] + [dt * row[-1] for row in a])  # dt a_i,i-1 (s)
    weights = jnp.asarray([dt * w for w in b])  # dt b_i (s)
    columns = tuple(y[:, j] for j in range(y.shape[1]))

    def stage(i, carry):
        k, total = carry
        k = f(t + offsets[i], jnp.stack(columns, axis=1) + steps[i] * jnp.stack(k, axis=1))
        k = tuple(k[:, j] for j in range(k.shape[1]))
        return k, tuple(s + weights[i] * kj for s, kj in zip(total, k))

    zeros = tuple(jnp.zeros_like(c) for c in columns)
    with jax.named_scope(STAGES_SCOPE):
        _, total = lax.fori_loop(0, len(b), stage, (zeros, zeros))
    return y + jnp.stack(total, axis=1)


def _increment(dt: float, weights, k):
    """``sum_i (dt w_i) k_i`` over the nonzero weights."""
    terms = [(dt * w) * ki for w, ki in zip(weights, k) if w]
    total = terms[0]
    for term in terms[1:]:
        total = total + term
    return total


def _multiple(value: float, dt: float, name: str) -> int:
    count = round(value / dt)
    if count < 1 or abs(count * dt - value) > 1e-9 * max(value, dt):
        raise ValueError(f"{name} = {value!r} s must be a positive multiple of dt = {dt!r} s")
    return count


class _Engine(Loop):
    """The closed loop of one batched run with its checked options and fixed-step pieces, shared by the
    NumPy loop of :func:`simulate_batch` and the compiled loop of :mod:`sailsim.sim.jax_backend`."""

    #: Whether the controller is the object of earlier engines, what the derivative reads of it unchanged
    #: (a learning environment's own): engines alike then share the derivative's code even where it is
    #: continuous (:class:`sailsim.sim.straight.StraightLoop`, :meth:`use_columns`).
    kept_controller = False

    def __init__(self, model, boat, state0, *, t_final, dt, method, environment, wind, current, delta_s,
                 delta_r, controller, actuators, sensors, exact, record_every, mean_window, mean_columns):
        wind, current = (v if callable(v) else np.asarray(v, dtype=float) for v in (wind, current))
        # a non-finite command fails its boat (flag_commands), not the run
        super().__init__(model, boat, environment, wind, current,
                         OpenLoop(delta_s, delta_r) if controller is None else controller,
                         actuators=actuators, sensors=sensors, exact=exact, check=False)
        n = self.n
        shape = np.shape(state0)
        if len(shape) != 2 or shape[1] not in ((n, n + 2) if self.servo else (n,)):
            raise ValueError(f"state0 must be (N, {n}) for the {self.model.name} model"
                             f"{f' (or (N, {n + 2}) with the servo angles)' if self.servo else ''}"
                             f", got shape {shape}")
        if method not in METHODS:
            raise ValueError(f"method {method!r}: expected one of {', '.join(METHODS)}")
        self.count, self.dt, self.method = shape[0], dt, method
        self.n_steps = _multiple(t_final, dt, "t_final")
        period = self.controller.period
        self.every = _multiple(period, dt, "the controller's period") if period is not None else 0
        self.every_sensor = (_multiple(1.0 / sensors.rate, dt, "the sensors' period")
                             if sensors is not None else 0)
        self.mean_columns = tuple(mean_columns)
        self.n_mean = _multiple(mean_window, dt, "mean_window") if self.mean_columns else 0
        if self.n_mean > self.n_steps:
            raise ValueError(f"mean_window = {mean_window!r} s is longer than t_final = {t_final!r} s")
        self.record_every = record_every
        self.n_rows = self.n_steps // record_every + 1 if record_every else 0

    def begin(self, state0):
        """``(y, hold)`` at ``t = 0`` from ``state0`` ``(N, n)`` or ``(N, n + 2)`` (with servo angles)."""
        angles0 = state0[:, self.n:self.n + 2] if self.servo and state0.shape[1] == self.n + 2 else None
        return self.start(state0[:, :self.n], angles0)

    def flag_commands(self, bad_time, t, y, hold):
        """``bad_time`` ``(N, 2)`` with the sample time ``t`` (s) set where a boat's command angle is first
        not finite (NaN: none yet); such a boat's state goes non-finite at the next step and it fails."""
        xp = namespace(y)
        command = self.command(t, y, hold)
        if xp is np and np.isfinite(command.delta_s).all() and np.isfinite(command.delta_r).all():
            return bad_time  # NumPy, every angle finite: nothing to set
        bad = xp.stack([~xp.isfinite(command.delta_s), ~xp.isfinite(command.delta_r)], axis=1)
        return xp.where(bad & xp.isnan(bad_time), t, bad_time)

    def advance(self, y, hold, failed, t_failed, t_new):
        """One step to ``t_new``; a boat whose new state is not finite fails and keeps its old state (in
        NumPy: through the straight-line code of :mod:`sailsim.sim.straight` for one boat, of
        :mod:`sailsim.sim.columns` for N)."""
        xp = namespace(y)
        derivative = self.derivative
        if xp is np and self.count == 1:
            if "straight" not in self.__dict__:
                # a learning environment builds an engine a step: their code shared, whatever their winds
                self.straight = StraightLoop(self, trace_flows=False, kept=self.kept_controller)
            derivative = self.straight.derivative
        elif xp is np and "columns" in self.__dict__:
            derivative = self.columns.derivative
        new = rk_step(lambda s, z: derivative(s, z, hold), t_new - self.dt, y, self.dt, self.method)
        finite = xp.all(xp.isfinite(new), axis=1)
        if xp is np and finite.all() and not failed.any():  # NumPy, all well: nothing to select
            return new, failed, t_failed
        bad = ~finite & ~failed
        failed = failed | bad
        return xp.where(failed[:, None], y, new), failed, xp.where(bad, t_new, t_failed)

    def use_columns(self, share: bool = False) -> None:
        """Run N boats' derivative and samples through straight-line NumPy code (``self.columns``, a
        :class:`sailsim.sim.columns.ColumnsLoop`, its derivative's code shared with earlier engines of the
        same boats where ``share``: with a continuous controller, whose numbers the code holds, only a
        :attr:`kept_controller`) for N >= 2: the NumPy driver's choice, made there (the JAX engine's
        attributes are its compiled run's key)."""
        if self.count > 1 and not (share and self.continuous and not self.kept_controller):
            self.columns = ColumnsLoop(self, self.count, share)

    def summands(self, t, y, hold):
        """The values of ``mean_columns`` at one step end ``t`` (s), a tuple of ``(N,)``."""
        names, plant = self.model.state_names, y[:, :self.n]
        wanted = [c for c in self.mean_columns if c in DIAGNOSTICS]
        extra = (diagnostics(self.model, plant, flow_at(self.wind, t), flow_at(self.current, t), wanted)
                 if wanted else {})
        extra["delta_s"], extra["delta_r"] = self.angles(t, y, hold)
        return tuple(plant[:, names.index(c)] if c in names else extra[c] for c in self.mean_columns)

    def result(self, history, final, final_outputs, sums, failed, t_failed, bad_time) -> BatchResult:
        """The :class:`BatchResult` from the loop's NumPy arrays: ``history`` ``(states (n_rows, N, n),
        angles (n_rows, N, 2), outputs name -> (n_rows, N))``, ``final`` ``(states, angles)``, ``bad_time``
        of :meth:`flag_commands`."""
        states, angles, outputs = history
        commanded = ~np.all(np.isnan(bad_time), axis=1)
        failed = failed | commanded
        t_failed = np.where(commanded, np.nanmin(np.where(commanded[:, None], bad_time, 0.0), axis=1),
                            t_failed)
        means = {c: np.where(failed, math.nan, total / max(self.n_mean, 1))
                 for c, total in zip(self.mean_columns, sums)}
        return BatchResult(model=self.model, t=self.dt * (self.record_every or 1) * np.arange(self.n_rows),
                           states=states, delta_s=angles[:, :, 0], delta_r=angles[:, :, 1], final=final[0],
                           final_delta_s=final[1][:, 0], final_delta_r=final[1][:, 1], means=means,
                           outputs=outputs, final_outputs=final_outputs, success=~failed, t_failed=t_failed,
                           bad_command=bad_time, wind=self.wind, current=self.current)


def simulate_batch(model, boat: Boat, state0, *, t_final: float, dt: float = 0.05, method: str = "rk4",
                   environment: Environment = Environment(), wind=(0.0, 0.0, 0.0), current=(0.0, 0.0, 0.0),
                   delta_s=0.0, delta_r=0.0, controller=None, actuators=None, sensors=None,
                   exact: bool = True, record_every: int | None = None, mean_window: float = 0.0,
                   mean_columns=()) -> BatchResult:
    """Integrate N boats from ``state0`` to ``t_final`` with fixed steps ``dt`` (s).

    - ``model``: ``"3dof"``, ``"4dof"``, ``"6dof"`` or a :class:`Model`; ``boat``: a :class:`Boat`
      whose fields are scalars or ``(N,)`` arrays (``(N, 3)`` for triples);
    - ``state0``: ``(N, n)`` plant states in ``model.state_names`` order (with servo actuators it may
      carry ``delta_s, delta_r`` as two more columns; else they start at the first commands);
    - ``method``: a key of :data:`METHODS`; ``t_final`` must be a multiple of ``dt``;
    - ``wind``, ``current``: inertial velocities (m/s), ``(3,)`` shared or ``(N, 3)``
      (:func:`sailsim.physics.frames.wind_velocity` turns speed and direction into one), or functions
      of ``t`` (s) returning them (:mod:`sailsim.environment`), evaluated at every stage time;
    - ``controller``: a controller of :mod:`sailsim.control.interface` for the N boats (its period a
      multiple of ``dt``); None: open loop at ``delta_s``, ``delta_r`` (rad, scalars or ``(N,)``);
    - ``actuators``: None or a :class:`sailsim.scenario.Actuators` (``kind = "servo"`` adds the angle
      states, first-order lag with rate limit, as in the single-boat path);
    - ``sensors``: None or a :class:`sailsim.scenario.Sensors` (fields scalars or ``(N,)``; its period a
      multiple of ``dt``);
    - ``exact``: the exact foil force (1) or the simplified (12)-(13);
    - ``record_every``: store every k-th step (None: no history);
    - ``mean_window`` (s, a multiple of ``dt``) and ``mean_columns``: means of these columns (state
      names, ``delta_s``, ``delta_r`` or the diagnostics ``speed``, ``leeway``, ``aws``, ``awa``,
      ``tws``, ``twa``) over the values at the last ``mean_window / dt`` step ends, ``t_final`` included.
    """
    engine = _Engine(model, boat, state0, t_final=t_final, dt=dt, method=method, environment=environment,
                     wind=wind, current=current, delta_s=delta_s, delta_r=delta_r, controller=controller,
                     actuators=actuators, sensors=sensors, exact=exact, record_every=record_every,
                     mean_window=mean_window, mean_columns=mean_columns)
    count, n_steps = engine.count, engine.n_steps
    engine.use_columns()
    code = getattr(engine, "columns", engine)  # its samples and summands through the columns code
    keep_freed_memory()
    failed, t_failed = np.zeros(count, dtype=bool), np.full(count, math.nan)
    with np.errstate(all="ignore"):
        y, hold = engine.begin(np.array(state0, dtype=float))
        bad_time = engine.flag_commands(np.full((count, 2), math.nan), 0.0, y, hold)
        rows = [engine.row(0.0, y, hold)] if engine.n_rows else []
        sums = [np.zeros(count) for _ in engine.mean_columns]
        for step in range(1, n_steps + 1):
            t = step * dt
            y, failed, t_failed = engine.advance(y, hold, failed, t_failed, t)
            if step < n_steps:
                if engine.every_sensor and step % engine.every_sensor == 0:
                    hold = engine.measure(t, y, hold, step // engine.every_sensor)
                if engine.every and step % engine.every == 0:
                    y, hold = code.sample(t, y, hold)
                    bad_time = engine.flag_commands(bad_time, t, y, hold)
            if record_every and step % record_every == 0:
                rows.append(engine.row(t, y, hold))
            if step > n_steps - engine.n_mean:
                sums = [total + value for total, value in zip(sums, code.summands(t, y, hold))]
        final = engine.row(t_final, y, hold)
    return engine.result(stack_rows(rows, final), final[:2], final[2], sums, failed, t_failed, bad_time)


def stack_rows(rows, final):
    """The history arrays ``(states, angles, outputs)`` of a list of :meth:`Loop.row` values, each stacked
    on a first axis of rows (no rows: empty arrays shaped like ``final``, a row)."""
    if not rows:
        states, angles, outputs = final
        return (np.empty((0, *states.shape)), np.empty((0, *angles.shape)),
                {name: np.empty((0, *np.shape(v))) for name, v in outputs.items()})
    return (np.stack([r[0] for r in rows]), np.stack([r[1] for r in rows]),
            {name: np.stack([r[2][name] for r in rows]) for name in rows[0][2]})

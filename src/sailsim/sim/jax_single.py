"""One boat compiled with JAX: each segment of :class:`sailsim.sim.single.Run` as one jitted call.

A segment (between sample instants or breakpoints) is what the scipy path hands to ``scipy.integrate.RK45``:
here the same method runs compiled, step for step as scipy takes them, so that the numbers agree with the
NumPy path to the solver's tolerance (in practice far closer): the Dormand-Prince 5(4) pair
(Dormand and Prince, "A family of embedded Runge-Kutta formulae", J. Comp. Appl. Math. 6, 1980) with
Shampine's dense output, its tableau read from ``scipy.integrate.RK45`` itself, and scipy's step control
(an RMS error norm scaled by ``atol + rtol max(|y|, |y_new|)``; the step times ``0.9 err^(-1/5)``, within
``[0.2, 10]``, not grown after a rejection; a step below ten spacings of the floats at ``t`` fails).

The call also takes the segment's sample (sensors, then the controller, as :class:`sailsim.sim.core.Loop`
does) and records the rows at the output times that fall in it.  The run's numbers (boat, environment,
wind, current, the controller's and sensors' settings) are one packed argument, so a scenario of the same
shape (model, controller and sensor kinds, number of output rows per segment) reuses the compiled code;
JAX's persistent compilation cache (:func:`sailsim.sim.jax_backend.enable_cache`) keeps it between runs, and
:mod:`sailsim.sim.programs` the traced program (a later process loads it instead of tracing the loop).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from . import watch
from .jax_backend import _build, _jax, _split
from .programs import Program

__all__ = ["RUNNING", "DONE", "TOO_SMALL", "NON_FINITE", "BUDGET", "BAD_COMMAND", "EVENT", "WATCHED",
           "CompiledSegments"]

#: Segment outcomes (``WATCHED``: a verdict of :func:`sailsim.sim.watch.watch`).
RUNNING, DONE, TOO_SMALL, NON_FINITE, BUDGET, BAD_COMMAND, EVENT, WATCHED = range(8)

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0  # scipy's step-size control (scipy.integrate._ivp.rk)
_DATA = ("boat", "environment", "wind", "current", "controller", "actuators", "sensors")
#: XLA's options for the one-boat program: on a CPU, XLA's older loop emitter for its fused operations
#: (the newer, of MLIR, took twice the time to compile this program of many small operations, and runs it
#: no faster: ``benchmarks/first_call.py``); an option of XLA's CPU compiler only (not tried on a GPU)
COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def _pack(leaves):
    """The leaves as one float64 vector and the ``(shape, dtype)`` of each, to unpack them in the
    compiled code."""
    arrays = [np.asarray(leaf) for leaf in leaves]
    layout = tuple((a.shape, a.dtype.str) for a in arrays)
    vector = np.concatenate([a.astype(float).ravel() for a in arrays]) if arrays else np.zeros(0)
    return vector, layout


def _unpack(jnp, vector, layout):
    leaves, start = [], 0
    for shape, dtype in layout:
        size = math.prod(shape)
        leaves.append(vector[start:start + size].reshape(shape).astype(dtype))
        start += size
    return leaves


def _bucket(count: int) -> int:
    """``count`` rounded up to a power of two (at least 2): arrays of a few sizes, so few compilations (a
    served run's first call, with the rows at 0 and at its first sample, and its later ones, one row each,
    share one)."""
    return 1 << (max(count, 2) - 1).bit_length()


class CompiledSegments:
    """The compiled integrator of a :class:`sailsim.sim.core.Loop` with one boat: any number of segments in
    one call (:meth:`__call__`).

    Its first call traces the loop: a controller that cannot be traced raises a ``jax.errors.JAXTypeError``
    then (the call is pure: nothing has changed, the caller may go on without it).
    """

    def __init__(self, loop, y, hold):
        jax = _jax()
        leaves: list = []
        skeleton = _split(tuple(getattr(loop, name) for name in _DATA), leaves)
        self.params, layout = _pack(leaves)
        static = tuple((name, value) for name, value in vars(loop).items()
                       if name not in _DATA and name != "check")
        self.function = _compiled(static, skeleton, layout)
        self.names = list(loop.outputs(0.0, y, hold))  # the controller's columns, in their order
        # the hold between calls as NumPy arrays: cheap to read in between, and of one type for the jit
        self.hold, self.numpy = hold, functools.partial(jax.tree_util.tree_map, np.asarray)

    def __call__(self, y, segments, times, solver, watched):
        """Integrate ``segments`` from ``y`` ``(1, m)``, each ``(t0, t1, horizon, measure, sample, k)``: at
        ``t0`` the sensors' update ``k`` (if ``measure``) and the controller's sample (if ``sample``), then
        RK45 to ``t1`` (none if ``t1 = t0``), the rows at the output ``times`` up to ``horizon`` recorded.
        ``solver``: ``(rtol, atol, max_step, steps left, t_final, max_steps, steps so far)``; ``watched``:
        the counts of :func:`sailsim.sim.watch.watch` so far.  Returns ``(y, t, status, rows, count, bad,
        steps, event, watched, verdict, h, hr)``: the state and time reached, the outcome (``DONE`` when
        every segment was), the rows (as :meth:`Loop.row`, stacked), how many were recorded, for
        ``BAD_COMMAND`` which angle was not finite, the steps tried, :meth:`Loop.event` at the end, the
        watched counts, their verdict and the last accepted step ``h`` (s) and its ``h rho``."""
        columns = np.zeros((6, _bucket(len(segments))))
        columns[:, :len(segments)] = np.array(segments, dtype=float).T
        out = np.full(_bucket(len(times)), np.inf)
        out[:len(times)] = times
        rtol, atol, max_step, budget, t_final, max_steps, tries = solver
        result = self.function(self.params, self.numpy(self.hold), np.asarray(y, dtype=float), *columns[:3],
                               columns[3] > 0, columns[4] > 0, columns[5].astype(np.int64), len(segments),
                               out, len(times), float(rtol), float(atol), float(max_step), int(budget),
                               float(t_final), float(max_steps), float(tries),
                               np.asarray(watched, dtype=float))
        y, hold, t, status, rows, count, bad, steps, code, watched, verdict, h, hr = result
        self.hold = self.numpy(hold)
        plant, angles, outputs = rows
        rows = (np.asarray(plant), np.asarray(angles),
                {name: np.asarray(outputs[name]) for name in self.names})
        return (np.asarray(y), float(t), int(status), rows, int(count), np.asarray(bad), int(steps),
                int(code),
                np.asarray(watched), int(verdict), float(h), float(hr))


@functools.lru_cache(maxsize=32)
def _compiled(static: tuple, skeleton, layout):
    """The jitted integrator for a loop's static attributes, data skeleton and packed layout."""
    jax = _jax()
    jnp, lax = jax.numpy, jax.lax
    from .core import Loop

    def run(params, hold, y0, starts, ends, horizons, measures, samples, ks, n_seg, out_times, n_out, rtol,
            atol, max_step, budget, t_final, max_steps, tries, watched):
        # the tableau read as the run is traced (a program loaded from the store needs no scipy)
        pair = watch.dopri5()
        A, B, C, E, P = (np.asarray(getattr(pair, name)) for name in ("A", "B", "C", "E", "P"))
        exponent = -1.0 / (pair.error_estimator_order + 1)
        # the six stages, then f_new = f(t + h, y_new) as a seventh whose row is B (FSAL): one loop
        STAGES = jnp.asarray(np.vstack([np.pad(A, ((0, 0), (0, 7 - A.shape[1]))),
                                        np.pad(B, (0, 7 - B.size))]))
        NODES = jnp.asarray(np.append(C, 1.0))
        B, E, P = (jnp.asarray(x) for x in (B, E, P))
        loop = object.__new__(Loop)
        loop.__dict__.update(static)
        loop.__dict__.update(zip(_DATA, _build(skeleton, iter(_unpack(jnp, params, layout)))))
        loop.check = False

        def record_until(hold, rows, j, limit, state_at):
            """Rows at the output times up to ``limit``, the state at each given by ``state_at(t)``."""
            def one(c):
                rows, j = c
                row = loop.row(out_times[j], state_at(out_times[j])[None, :], hold)
                return jax.tree_util.tree_map(lambda buffer, v: buffer.at[j].set(v[0]), rows, row), j + 1
            return lax.while_loop(lambda c: (c[1] < n_out) & (out_times[c[1]] <= limit), one, (rows, j))

        def segment(i, hold, y, rows, j, steps, watched):
            """Segment ``i``: its sample, then RK45 from ``starts[i]`` to ``ends[i]``, its rows recorded as it
            goes (those at ``starts[i]`` on its first attempt)."""
            t0, t1, horizon = starts[i], ends[i], horizons[i]
            hold = lax.cond(measures[i], lambda: loop.measure(t0, y, hold, ks[i]), lambda: hold)
            y, hold = lax.cond(samples[i], lambda: loop.sample(t0, y, hold), lambda: (y, hold))

            def attempt(c):
                t, y, f, h_abs, rejected, j, rows, status, steps, watched, _, last_h, last_hr, bad, fresh = c
                moving = status == RUNNING  # not on the one attempt of a segment of zero length
                # scipy's smallest step, floored: at t = 0 it is subnormal, and XLA flushes subnormals to 0
                min_step = jnp.maximum(10.0 * jnp.abs(jnp.nextafter(t, jnp.inf) - t), 1e-300)
                h_abs = jnp.where(rejected, h_abs, jnp.clip(h_abs, min_step, max_step))
                t_new = jnp.minimum(t + h_abs, t1)
                h = t_new - t

                def stage(s, c):
                    K, bad = c
                    rate, command = loop.rates(t + NODES[s] * h, (y + h * (STAGES[s] @ K))[None, :], hold)
                    finite = jnp.stack([jnp.isfinite(command.delta_s[0]), jnp.isfinite(command.delta_r[0])])
                    return K.at[s].set(rate[0]), jnp.where(s == 0, ~finite, bad)

                # a segment's first attempt starts from the first stage, f(t0, y0) (its row and node are 0),
                # and takes the command in force at t0 from it; a segment of zero length stops there; later
                # attempts start from the second: the derivative and the rows are traced once
                K, bad = lax.fori_loop(jnp.where(fresh, 0, 1), jnp.where(moving, STAGES.shape[0], 1), stage,
                                       (jnp.zeros((STAGES.shape[0], y.shape[0])).at[0].set(f), bad))
                stepping = moving & ~bad.any()
                y_new, f_new = y + h * (B @ K[:-1]), K[-1]
                scale = atol + jnp.maximum(jnp.abs(y), jnp.abs(y_new)) * rtol
                error_norm = jnp.sqrt(jnp.mean((h * (E @ K) / scale) ** 2))
                accepted = stepping & (error_norm < 1.0)
                factor = SAFETY * error_norm ** exponent  # Python's min and max, as scipy's (a NaN loses)
                growth = jnp.where(error_norm == 0.0, MAX_FACTOR,
                                   jnp.where(factor < MAX_FACTOR, factor, MAX_FACTOR))
                grown = h * jnp.where(rejected, jnp.minimum(1.0, growth), growth)
                shrunk = h * jnp.where(factor > MIN_FACTOR, factor, MIN_FACTOR)
                Q = K.T @ P  # (m, 4): Shampine's dense output

                def state_at(t_out):  # the rows at t0 (first attempt) hold y itself
                    dense = y + h * (Q @ jnp.cumprod(jnp.full(Q.shape[1], (t_out - t) / h)))
                    return jnp.where(t_out <= t + 1e-12, y, dense)

                limit = jnp.maximum(jnp.where(accepted, jnp.minimum(t_new + 1e-12, horizon), -jnp.inf),
                                    jnp.where(fresh, t + 1e-12, -jnp.inf))
                rows, j = record_until(hold, rows, j, limit, state_at)
                finite = jnp.all(jnp.isfinite(y_new))
                ended = loop.event(y_new[None, :])[0] > 0
                hr = watch.h_rho(h, K, y, y_new, jnp)
                counts, verdict = watch.watch(watched, t_new, h, tries + steps + 1, hr,
                                              (t_final, max_steps, max_step, rtol), jnp)
                status = jnp.where(accepted,
                                   jnp.where(finite,
                                             jnp.where(ended, EVENT,
                                                       jnp.where(verdict != watch.OK, WATCHED,
                                                                 jnp.where(t_new >= t1, DONE, RUNNING))),
                                             NON_FINITE),
                                   jnp.where(shrunk < min_step, TOO_SMALL, RUNNING))
                status = jnp.where((status == RUNNING) & (steps + 1 >= budget), BUDGET, status)
                status = jnp.where(bad.any(), BAD_COMMAND, jnp.where(moving, status, DONE))
                kept = accepted & finite & ~ended
                return (jnp.where(accepted, t_new, t), jnp.where(accepted, y_new, y),
                        jnp.where(accepted, f_new, K[0]), jnp.where(accepted, grown, shrunk), ~accepted, j,
                        rows, status, steps + stepping, jnp.where(kept, counts, watched),
                        jnp.where(kept, verdict, watch.OK), jnp.where(accepted, h, last_h),
                        jnp.where(accepted, hr, last_hr), bad, False)

            state = y[0]
            carry = (t0, state, jnp.zeros_like(state), jnp.minimum(max_step, t1 - t0), False, j, rows,
                     jnp.where(t0 >= t1, DONE, RUNNING), steps, watched, watch.OK, 0.0, 0.0,
                     jnp.zeros(2, dtype=bool), True)
            t, state, _, _, _, j, rows, status, steps, watched, verdict, h, hr, bad, _ = lax.while_loop(
                lambda c: (c[7] == RUNNING) | c[-1], attempt, carry)
            return hold, state[None, :], t, status, rows, j, bad, steps, watched, verdict, h, hr

        template = loop.row(starts[0], y0, hold)
        rows = jax.tree_util.tree_map(lambda v: jnp.zeros((out_times.shape[0],) + v.shape[1:], v.dtype),
                                      template)

        def next_segment(c):
            i, hold, y, t, status, rows, j, bad, steps, watched, _, _, _ = c
            hold, y, t, status, rows, j, bad, steps, watched, verdict, h, hr = segment(i, hold, y, rows, j,
                                                                                       steps, watched)
            return i + 1, hold, y, t, status, rows, j, bad, steps, watched, verdict, h, hr

        carry = (0, hold, y0, starts[0], DONE, rows, 0, jnp.zeros(2, dtype=bool), 0, watched, watch.OK, 0.0,
                 0.0)
        _, hold, y, t, status, rows, j, bad, steps, watched, verdict, h, hr = lax.while_loop(
            lambda c: (c[0] < n_seg) & (c[4] == DONE), next_segment, carry)
        return y, hold, t, status, rows, j, bad, steps, loop.event(y)[0], watched, verdict, h, hr

    return Program(jax.jit(run), (__name__, static, skeleton, layout), COMPILER_OPTIONS)

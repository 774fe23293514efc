"""The batched engine compiled with JAX: :func:`simulate_batch_jax` (``pip install 'sailsim[jax]'``).

Same arguments, same :class:`~sailsim.sim.batch.BatchResult`, same kernels and engine pieces as
:func:`sailsim.sim.batch.simulate_batch`: the model's ``rhs`` runs under ``jax.numpy`` (the kernels
take their namespace from their arrays), the steps in ``lax.scan``, the whole run in one ``jax.jit``,
compiled once per configuration and shapes (the parameters are its arguments, see
:func:`simulate_batch_jax`).  JAX is imported on the first call, which also switches JAX to float64
(``jax_enable_x64``): the numbers are the NumPy engine's to rounding.

A controller must then be traceable: written with the array namespace of its inputs (``t`` is a
traced scalar, ``state`` a JAX array), memory a pytree of arrays.  The run goes on the default JAX
device (a GPU where one is installed).  Wind and current given as functions of ``t`` must be
traceable too: :class:`sailsim.environment.WindSeries` and :class:`sailsim.environment.SinusoidalCurrent`
are (named tuples, their arrays become arguments of the compiled run); another function is a constant
of the compiled code.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from .batch import BatchResult, _Engine, simulate_batch

__all__ = ["simulate_batch_jax"]


def _jax():
    try:
        import jax
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError("the JAX backend needs JAX: pip install 'sailsim[jax]'") from error
    jax.config.update("jax_enable_x64", True)
    return jax


#: The engine's attributes that are data (traced arguments of the compiled run); the others are static.
_DATA = ("boat", "environment", "wind", "current", "controller", "actuators")


def _split(obj, leaves: list):
    """The skeleton of ``obj`` (hashable), its numbers and arrays appended to ``leaves``.

    Numbers (not bools) and arrays are leaves, a tuple of numbers one array leaf; other tuples,
    dataclasses and objects with attributes (a controller) are walked; anything else (strings, None,
    functions) is kept in the skeleton as is.
    """
    if (isinstance(obj, (int, float, np.generic)) and not isinstance(obj, bool)) or hasattr(obj, "__array_namespace__"):
        leaves.append(obj)  # a number, a NumPy or JAX array
        return None
    if isinstance(obj, tuple) and obj and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in obj):
        leaves.append(np.asarray(obj, dtype=float))
        return None
    if isinstance(obj, tuple):
        return type(obj), tuple(_split(x, leaves) for x in obj)
    if dataclasses.is_dataclass(obj) or (hasattr(obj, "__dict__") and not callable(obj)):
        return type(obj), tuple((name, _split(value, leaves)) for name, value in vars(obj).items())
    return "static", obj


def _build(skeleton, leaves):
    """``obj`` back from :func:`_split`'s skeleton, with the values of the iterator ``leaves``."""
    if skeleton is None:
        return next(leaves)
    kind, parts = skeleton
    if kind == "static":
        return parts
    if issubclass(kind, tuple):
        items = [_build(p, leaves) for p in parts]
        return kind(*items) if hasattr(kind, "_fields") else kind(items)
    obj = object.__new__(kind)  # frozen dataclasses too: their fields are set as stored, not re-checked
    obj.__dict__.update((name, _build(p, leaves)) for name, p in parts)
    return obj


@functools.lru_cache(maxsize=16)
def _compiled(static: tuple, skeleton):
    """The jitted run for an engine's static attributes and data skeleton (cached: equal shapes compile once)."""
    jax = _jax()
    jnp, lax = jax.numpy, jax.lax

    def run(leaves, state0):
        engine = object.__new__(_Engine)
        engine.__dict__.update(static)
        engine.__dict__.update(zip(_DATA, _build(skeleton, iter(leaves))))
        n, n_steps, every, n_mean, dt = engine.n, engine.n_steps, engine.every, engine.n_mean, engine.dt
        record_every = engine.record_every or n_steps

        def step(carry, k):
            y, memory, cmd_s, cmd_r, failed, t_failed, sums = carry
            t = k * dt
            y, failed, t_failed = engine.advance(y, failed, t_failed, cmd_s, cmd_r, t)
            memory, cmd_s, cmd_r = lax.cond((k % every == 0) & (k < n_steps),
                                            lambda: engine.commands(memory, t, y[:, :n]),
                                            lambda: (memory, cmd_s, cmd_r))
            if n_mean:
                sums = lax.cond(k > n_steps - n_mean,
                                lambda: tuple(s + v for s, v in zip(sums, engine.summands(t, y, cmd_s, cmd_r))),
                                lambda: sums)
            return (y, memory, cmd_s, cmd_r, failed, t_failed, sums), None

        def chunk(carry, ks):
            carry, _ = lax.scan(step, carry, ks)
            return carry, engine.row(carry[0], carry[2], carry[3])

        y, memory, cmd_s, cmd_r = engine.start(state0)
        count = engine.count
        carry = (y, memory, cmd_s, cmd_r, jnp.zeros(count, dtype=bool), jnp.full(count, math.nan),
                 tuple(jnp.zeros(count) for _ in engine.mean_columns))
        first = engine.row(y, cmd_s, cmd_r)
        n_chunks = n_steps // record_every
        steps = jnp.arange(1, n_steps + 1)
        carry, rows = lax.scan(chunk, carry, steps[:n_chunks * record_every].reshape(n_chunks, record_every))
        carry, _ = lax.scan(step, carry, steps[n_chunks * record_every:])
        y, _, cmd_s, cmd_r, failed, t_failed, sums = carry
        return jnp.concat([first[None], rows]), y, engine.angles(y, cmd_s, cmd_r), sums, failed, t_failed

    return jax.jit(run)


def simulate_batch_jax(model, boat, state0, **options) -> BatchResult:
    """:func:`sailsim.sim.batch.simulate_batch` (same keyword arguments and defaults), compiled with JAX.

    The parameters (boat, environment, wind, current, the controller's numbers) are arguments of the
    compiled function, not constants in it: a later call with the same options, shapes and controller
    type reuses the compiled code (a sweep's chunks of equal size compile once).
    """
    jax = _jax()
    engine = _Engine(model, boat, state0, **{**simulate_batch.__kwdefaults__, **options})
    leaves: list = []
    skeleton = _split(tuple(getattr(engine, name) for name in _DATA), leaves)
    static = tuple((name, value) for name, value in vars(engine).items() if name not in _DATA)
    run = _compiled(static, skeleton)
    history, y, angles, sums, failed, t_failed = run(leaves, jax.numpy.asarray(state0, dtype=jax.numpy.float64))
    history = np.asarray(history) if engine.n_rows else np.empty((0, engine.count, engine.n + 2))
    return engine.result(history, np.asarray(y), tuple(np.asarray(a) for a in angles),
                         [np.asarray(s) for s in sums], np.asarray(failed), np.asarray(t_failed))

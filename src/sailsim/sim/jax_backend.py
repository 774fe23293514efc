"""The batched engine compiled with JAX: :func:`simulate_batch_jax` (``pip install 'sailsim[jax]'``).

Same arguments, same :class:`~sailsim.sim.batch.BatchResult`, same kernels and engine pieces as
:func:`sailsim.sim.batch.simulate_batch`: the model's ``rhs`` runs under ``jax.numpy`` (the kernels
take their namespace from their arrays), the steps in ``lax.scan``, the whole run in one ``jax.jit``,
compiled once per configuration and shapes (the parameters are its arguments, see
:func:`simulate_batch_jax`).  JAX is imported on the first call, which also switches JAX to float64
(``jax_enable_x64``): the numbers are the NumPy engine's to rounding.

A controller must then be traceable: written with the array namespace of its observation (``t`` is a
traced scalar, the observation's fields JAX arrays), its state a pytree of arrays.  A non-finite command
is caught at the sample instants and raises the same :class:`sailsim.io.InputError` as the NumPy engine,
after the run.  The run goes on the default JAX
device (a GPU where one is installed).  Wind and current given as functions of ``t`` must be
traceable too: :class:`sailsim.environment.WindSeries` and :class:`sailsim.environment.SinusoidalCurrent`
are (named tuples, their arrays become arguments of the compiled run); another function is a constant
of the compiled code.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os

import numpy as np

from .batch import BatchResult, _Engine, simulate_batch, stack_rows

__all__ = ["simulate_batch_jax"]


def _jax():
    try:
        import jax
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError("the JAX backend needs JAX: pip install 'sailsim[jax]'") from error
    jax.config.update("jax_enable_x64", True)
    enable_cache(jax)
    return jax


def enable_cache(jax) -> None:
    """JAX's persistent compilation cache in ``$SAILSIM_CACHE`` or ``~/.cache/sailsim/jax`` (unless JAX was
    given a cache directory already): a compiled run is compiled once per machine, not once per process."""
    if jax.config.jax_compilation_cache_dir:
        return
    default = os.path.join(os.path.expanduser("~"), ".cache", "sailsim", "jax")
    jax.config.update("jax_compilation_cache_dir", os.environ.get("SAILSIM_CACHE", default))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


#: The engine's attributes that are data (traced arguments of the compiled run); the others are static.
_DATA = ("boat", "environment", "wind", "current", "controller", "actuators", "sensors")


def _split(obj, leaves: list):
    """The skeleton of ``obj`` (hashable), its numbers and arrays appended to ``leaves``.

    Floats and arrays are leaves, a tuple of numbers one array leaf; other tuples, dataclasses and
    objects with attributes (a controller) are walked; anything else (Python ints such as counts and
    sample ratios, bools, strings, None, functions) is static, kept in the skeleton as is.
    """
    if isinstance(obj, (float, np.floating)) or hasattr(obj, "__array_namespace__"):
        leaves.append(obj)  # a number, a NumPy or JAX array
        return None
    if isinstance(obj, tuple) and obj and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                              for x in obj):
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
    """The jitted run for an engine's static attributes and data skeleton
    (cached: equal shapes compile once)."""
    jax = _jax()
    jnp, lax = jax.numpy, jax.lax

    def run(leaves, state0):
        engine = object.__new__(_Engine)
        engine.__dict__.update(static)
        engine.__dict__.update(zip(_DATA, _build(skeleton, iter(leaves))))
        n_steps, every, every_sensor, n_mean, dt = (engine.n_steps, engine.every, engine.every_sensor,
                                                    engine.n_mean, engine.dt)
        record_every = engine.record_every or n_steps

        def step(carry, k):
            y, hold, failed, t_failed, sums, bad_time = carry
            t = k * dt
            y, failed, t_failed = engine.advance(y, hold, failed, t_failed, t)
            live = k < n_steps
            if every_sensor:
                hold = lax.cond(live & (k % every_sensor == 0),
                                lambda: engine.measure(t, y, hold, k // every_sensor), lambda: hold)
            if every:
                y, hold = lax.cond(live & (k % every == 0), lambda: engine.sample(t, y, hold),
                                   lambda: (y, hold))
                bad_time = lax.cond(live & (k % every == 0),
                                    lambda: engine.flag_commands(bad_time, t, y, hold),
                                    lambda: bad_time)
            if n_mean:
                sums = lax.cond(k > n_steps - n_mean,
                                lambda: tuple(s + v for s, v in zip(sums, engine.summands(t, y, hold))),
                                lambda: sums)
            return (y, hold, failed, t_failed, sums, bad_time), None

        def chunk(carry, ks):
            carry, _ = lax.scan(step, carry, ks)
            return carry, engine.row(ks[-1] * dt, carry[0], carry[1])

        y, hold = engine.begin(state0)
        count = engine.count
        carry = (y, hold, jnp.zeros(count, dtype=bool), jnp.full(count, math.nan),
                 tuple(jnp.zeros(count) for _ in engine.mean_columns),
                 engine.flag_commands(jnp.full((count, 2), math.nan), 0.0, y, hold))
        first = engine.row(0.0, y, hold)
        n_chunks = n_steps // record_every
        steps = jnp.arange(1, n_steps + 1)
        carry, rows = lax.scan(chunk, carry, steps[:n_chunks * record_every].reshape(n_chunks, record_every))
        carry, _ = lax.scan(step, carry, steps[n_chunks * record_every:])
        y, hold, failed, t_failed, sums, bad_time = carry
        history = jax.tree_util.tree_map(lambda a, b: jnp.concat([a[None], b]), first, rows)
        return history, engine.row(n_steps * dt, y, hold), sums, failed, t_failed, bad_time

    return jax.jit(run)


def simulate_batch_jax(model, boat, state0, **options) -> BatchResult:
    """:func:`sailsim.sim.batch.simulate_batch` (same keyword arguments and defaults), compiled with JAX.

    The parameters (boat, environment, wind, current, the controller's and sensors' numbers) are arguments
    of the compiled function, not constants in it: a later call with the same options, shapes and
    controller type reuses the compiled code (a sweep's chunks of equal size compile once).
    """
    jax = _jax()
    engine = _Engine(model, boat, state0, **{**simulate_batch.__kwdefaults__, **options})
    leaves: list = []
    skeleton = _split(tuple(getattr(engine, name) for name in _DATA), leaves)
    static = tuple((name, value) for name, value in vars(engine).items() if name not in _DATA)
    run = _compiled(static, skeleton)
    history, final, sums, failed, t_failed, bad_time = jax.tree_util.tree_map(
        np.asarray, run(leaves, jax.numpy.asarray(state0, dtype=jax.numpy.float64)))
    history = history if engine.n_rows else stack_rows([], final)
    return engine.result(history, final[:2], final[2], list(sums), failed, t_failed, bad_time)

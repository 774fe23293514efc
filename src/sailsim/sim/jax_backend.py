"""The batched engine compiled with JAX: :func:`simulate_batch_jax` (``pip install 'sailsim[jax]'``).

Same arguments, same :class:`~sailsim.sim.batch.BatchResult`, same kernels and engine pieces as
:func:`sailsim.sim.batch.simulate_batch`: the model's ``rhs`` runs under ``jax.numpy`` (the kernels
take their namespace from their arrays), the steps in ``lax.scan``, the whole run in one ``jax.jit``
(compiled again for each call).  JAX is imported on the first call, which also switches JAX to
float64 (``jax_enable_x64``): the numbers are the NumPy engine's to rounding.

A controller must then be traceable: written with the array namespace of its inputs (``t`` is a
traced scalar, ``state`` a JAX array), memory a pytree of arrays.  The run goes on the default JAX
device (a GPU where one is installed).
"""

from __future__ import annotations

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


def simulate_batch_jax(model, boat, state0, **options) -> BatchResult:
    """:func:`sailsim.sim.batch.simulate_batch` (same keyword arguments and defaults), compiled with JAX."""
    jax = _jax()
    jnp, lax = jax.numpy, jax.lax
    defaults = dict(simulate_batch.__kwdefaults__)
    engine = _Engine(model, boat, state0, **{**defaults, **options})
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
                            lambda: tuple(s + v for s, v in zip(sums, engine.summands(y, cmd_s, cmd_r))),
                            lambda: sums)
        return (y, memory, cmd_s, cmd_r, failed, t_failed, sums), None

    def chunk(carry, ks):
        carry, _ = lax.scan(step, carry, ks)
        return carry, engine.row(carry[0], carry[2], carry[3])

    @jax.jit
    def run(state0):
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

    history, y, angles, sums, failed, t_failed = run(jnp.asarray(state0, dtype=jnp.float64))
    history = np.asarray(history) if engine.n_rows else np.empty((0, engine.count, n + 2))
    return engine.result(history, np.asarray(y), tuple(np.asarray(a) for a in angles),
                         [np.asarray(s) for s in sums], np.asarray(failed), np.asarray(t_failed))

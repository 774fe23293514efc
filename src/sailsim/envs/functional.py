"""The environments as pure JAX functions, for training entirely on the device (``pip install
'sailsim[gym,jax]'``).

:class:`SailFuncEnv` is Gymnasium's functional form (:class:`gymnasium.experimental.functional.FuncEnv`) of
one environment: ``initial(rng)``, ``transition(state, action, rng)``, ``observation``, ``reward``,
``terminal`` (and :meth:`SailFuncEnv.truncated`), pure functions of an explicit state (an
:class:`sailsim.envs.episodes.EpisodeState` of one boat) on which ``jax.jit`` and ``jax.vmap`` apply;
Gymnasium's ``FunctionalJaxEnv`` wraps it as a ``gymnasium.Env`` (``transform(jax.jit)`` first: the jitted
functions' programs are kept between processes).  They run the code of the NumPy
environments (:class:`sailsim.envs.episodes.Episodes`, the batched engine's pieces) traced by JAX, in
float64: given the same draws, an episode is the NumPy environment's to rounding.  The draws come from
JAX's generator (``rng`` keys), so a key and a NumPy seed give different episodes.

:func:`vector_functions` gives the jitted ``reset`` and ``step`` of N boats (``jax.vmap`` of these) with
Gymnasium's next-step autoreset, the form the benchmark and the training example use; their programs are
kept between processes (:class:`sailsim.sim.programs.Program`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

from gymnasium.experimental.functional import FuncEnv

from ..sim.jax_backend import _jax
from ..sim.programs import Program, module_states
from .gym_env import _spaces, make_episodes, tree_map

__all__ = ["SailFuncEnv", "VectorState", "vector_functions"]


class SailFuncEnv(FuncEnv):
    """One environment of ``task`` as pure functions (arguments those of :class:`sailsim.envs.SailEnv`)."""

    def __init__(self, task: str, scenario=None, **options):
        self.jax = _jax()  # float64 on
        self.episodes = make_episodes(task, scenario, **options)
        self.observation_space, self.action_space = _spaces(self.episodes)
        super().__init__()

    def initial(self, rng, params=None):
        jax = self.jax
        keys = jax.random.split(rng)
        u = jax.random.uniform(keys[0], (1, self.episodes.draws), dtype=jax.numpy.float64)
        seed = jax.random.bits(keys[1], (1,), dtype=jax.numpy.uint64)
        return self.episodes.start(u, seed)

    def transition(self, state, action, rng=None, params=None):
        return self.episodes.step(state, action[None])

    def observation(self, state, rng=None, params=None):
        return self.episodes.observe(state)[0]

    def reward(self, state, action, next_state, rng=None, params=None):
        return self.episodes.reward(state, next_state)[0]

    def terminal(self, state, rng=None, params=None):
        return self.episodes.terminal(state)[0]

    def truncated(self, state, params=None):
        """Whether the episode's time is up (Gymnasium's functional form has no truncation of its own)."""
        return self.episodes.truncated(state)[0]

    def transform(self, func):
        """Gymnasium's transformation of the functions (``func`` of each); with ``jax.jit``, their programs
        are kept between processes (:class:`sailsim.sim.programs.Program`)."""
        if func is not self.jax.jit:
            return super().transform(func)
        parts = (__name__, type(self), self.episodes, module_states("sailsim.envs"))
        return super().transform(lambda method: Program(func(method), (*parts, method.__name__)))


class VectorState(NamedTuple):
    """N boats' states (each leaf with a leading axis N) and which ended at the last step ``(N,)``."""

    state: Any
    done: Any


def vector_functions(func_env: SailFuncEnv, num_envs: int):
    """``(reset, step)``, jitted, for ``num_envs`` boats of ``func_env``:

    - ``reset(key) -> (VectorState, observation (N, n))``;
    - ``step(vector_state, action (N, k), key) -> (vector_state, observation, reward, terminated,
      truncated)``, the boats whose episode ended at the previous step started anew (reward 0, not
      terminated nor truncated, their action ignored): Gymnasium's ``AutoresetMode.NEXT_STEP``.
    """
    jax = func_env.jax
    jnp = jax.numpy
    initial, transition = jax.vmap(func_env.initial), jax.vmap(func_env.transition)
    observation, reward = jax.vmap(func_env.observation), jax.vmap(func_env.reward)
    terminal, truncated = jax.vmap(func_env.terminal), jax.vmap(func_env.truncated)

    def reset(key):
        state = initial(jax.random.split(key, num_envs))
        return VectorState(state, jnp.zeros(num_envs, dtype=bool)), observation(state)

    def select(mask, new, old):
        return tree_map(lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b),
                        new, old)

    def step(vector_state, action, key):
        state, done = vector_state
        new = transition(state, action)
        rewards, ended = reward(state, action, new), terminal(new)
        cut = truncated(new) & ~ended
        new = jax.lax.cond(done.any(), lambda: select(done, initial(jax.random.split(key, num_envs)), new),
                           lambda: new)  # new episodes drawn only in the steps that need them
        rewards, ended, cut = jnp.where(done, 0.0, rewards), ended & ~done, cut & ~done
        return VectorState(new, ended | cut), observation(new), rewards, ended, cut

    # what the functions read: the environment, its class and the environments' modules (see Program)
    parts = (__name__, type(func_env), func_env.episodes, num_envs, module_states("sailsim.envs"))
    return Program(jax.jit(reset), (*parts, "reset")), Program(jax.jit(step), (*parts, "step"))

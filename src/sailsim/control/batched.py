"""The sampled heading controller for N boats at once, in the batched engine (:func:`sailsim.sim.simulate_batch`).

:class:`BatchedHeadingController` follows the engine's :class:`sailsim.sim.batch.SampledController`
protocol and computes its commands with the same kernel as the single-boat shell
(:func:`sailsim.control.heading.heading_commands`), so that a batched closed-loop run reproduces the
single-boat run with ``[control] sampling = f``: at each sample instant ``k / f`` it integrates
``c_hat`` over the period just ended (forward Euler with the previous sample's ``c_hat_dot``) and
computes ``delta_s, delta_r``, which the engine holds until the next sample.

Everything may be per boat: the gains ``k1..k4`` and a fixed sail angle as ``(N,)`` arrays, the
reference's ``headings`` ``(N, k)`` (times shared), ``rate`` and ``ramp_start`` ``(N,)``; wind and current
``(N, 3)``, or functions of ``t`` returning them (evaluated at each sample time).  The memory is ``(c_hat, c_hat_dot)``, each ``(N,)`` (rad/s^2, rad/s^3).  Written against the
array namespace of the plant states, so the JAX engine traces it unchanged.
"""

from __future__ import annotations

from ..models import get_model
from ..physics.frames import namespace
from .heading import heading_commands

__all__ = ["BatchedHeadingController"]


class BatchedHeadingController:
    """Heading control (19)-(22) with the rudder allocation and a sail rule, sampled, for N boats."""

    def __init__(self, control, boat, environment, model: str, wind, current):
        """``control`` a :class:`sailsim.scenario.HeadingControl` (fields floats or per-boat arrays, see the
        module docstring); ``boat``, ``environment`` as the engine's; ``wind``, ``current`` inertial
        ``(3,)`` or ``(N, 3)`` (m/s), or functions of ``t`` (s) returning them."""
        self.control, self.boat, self.environment = control, boat, environment
        self.kinematics = get_model(model).kinematics
        self.wind, self.current = wind, current

    def initial(self, state):
        """``c_hat = c_hat_dot = 0`` for plant states ``(N, n)``."""
        zero = namespace(state).zeros(state.shape[0])
        return zero, zero

    def step(self, memory, t, state, dt):
        """``((c_hat, c_hat_dot), delta_s, delta_r)`` at the sample time ``t`` (s), ``dt`` the sample period (s)."""
        c_hat, c_hat_dot = memory
        c_hat = c_hat + dt * c_hat_dot
        wind, current = (v(t) if callable(v) else v for v in (self.wind, self.current))
        out = heading_commands(self.control, self.boat, self.environment, self.kinematics, wind, current,
                               t, state, c_hat)
        return (c_hat, out.c_hat_dot), out.delta_s, out.delta_r

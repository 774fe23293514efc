"""One environment step of N boats: a control period of the batched engine's fixed RK4 steps.

An environment drives the closed loop of :class:`sailsim.sim.batch._Engine` (the engine of
:func:`sailsim.sim.simulate_batch`: the model's ``rhs``, actuators, zero-order hold, ``[sensors]``, the
controller) one control period at a time, in the engine's order: at a period's start the controller
samples (the agent's action just set as its setpoint), then each RK4 step is advanced, the sensors read
when due, and the controller sampled when due inside the period (a heading controller sampled faster
than the agent acts).  The code is written against the array namespace, so the same functions step
N boats in NumPy and, traced, under ``jax.jit`` / ``jax.vmap``.

Each boat keeps its own clock: times are ``(N,)`` arrays ``k dt`` (``k`` its number of fixed steps
since its episode began), so boats whose episodes restarted at different moments share one call.

The agent acts through one of two setpoint controllers (interface of
:mod:`sailsim.control.interface`), their setpoint set by the environment before each period:
:class:`CommandSetpoint` (sail and rudder angles, held over the period) or :class:`HeadingSetpoint` (a
heading reference tracked by the built-in heading controller, :func:`sailsim.control.heading_controller`).
"""

from __future__ import annotations

import importlib

import numpy as np

from ..control.interface import Command, HeadingCommand
from ..control.open_loop import OpenLoop
from ..physics.frames import namespace
from ..sim.batch import _Engine, _multiple
from ..sim.core import Hold

__all__ = ["CommandSetpoint", "HeadingSetpoint", "Stepper"]


class CommandSetpoint(OpenLoop):
    """The agent's sail and rudder angles ``delta_s``, ``delta_r`` (rad, ``(N,)``), sampled every
    ``period`` (s): :class:`sailsim.control.OpenLoop` with a sample period."""

    def __init__(self, period: float, delta_s=0.0, delta_r=0.0):
        super().__init__(delta_s, delta_r)
        self.period = period


class HeadingSetpoint:
    """A heading-level controller (interface of :mod:`sailsim.control.interface`): the agent's reference
    ``psi_ref`` (rad, ``(N,)``, its rates 0), sampled every ``period`` (s); no state."""

    def __init__(self, period: float, psi_ref=0.0):
        self.period, self.psi_ref = period, psi_ref

    def init(self, observation):
        return None

    def step(self, state, t, observation):
        return state, HeadingCommand(self.psi_ref)


class Stepper:
    """The fixed-step pieces of one control period.

    ``model``, ``boat``, ``environment``, ``current``, ``actuators``, ``sensors``, ``exact`` as for
    :func:`sailsim.sim.simulate_batch`; ``dt`` the RK4 step (s); ``period`` the control period (s), a
    multiple of ``dt`` and of the sensors' period; ``controller_period`` the period (s) of the
    controller the agent drives (None: sampled at the period's start only), of which ``period`` must be
    a multiple.
    """

    def __init__(self, model, boat, environment, current, *, actuators, sensors, exact: bool, dt: float,
                 period: float, controller_period: float | None, method: str = "rk4"):
        self.model, self.boat, self.environment, self.current = model, boat, environment, current
        self.actuators, self.sensors, self.exact, self.dt, self.method = actuators, sensors, exact, dt, method
        self.steps = _multiple(period, dt, "the control period")
        self.every_sensor = (_divisor(1.0 / sensors.rate, dt, self.steps, "the sensors' period") if sensors
                             else 0)
        self.every_sample = (_divisor(controller_period, dt, self.steps, "the controller's period")
                             if controller_period is not None else self.steps)

    def engine(self, count: int, wind, controller, sensors=None) -> _Engine:
        """The engine of ``count`` boats in ``wind`` (a function of the ``(N,)`` times) with ``controller``
        (``sensors``: these instead of the stepper's, e.g. with per-boat seeds)."""
        return _Engine(self.model, self.boat, ((0.0,) * len(self.model.state_names),) * count,
                       t_final=self.steps * self.dt, dt=self.dt, method=self.method,
                       environment=self.environment, wind=wind, current=self.current, delta_s=0.0,
                       delta_r=0.0, controller=controller, actuators=self.actuators,
                       sensors=self.sensors if sensors is None else sensors, exact=self.exact,
                       record_every=None, mean_window=0.0, mean_columns=())

    def begin(self, engine: _Engine, plant0):
        """``(y, hold)`` at ``t = 0`` from plant states ``(N, n)``: servo angles centred, sensors read
        (update 0), the controller initialised but not yet sampled (its first sample is the first step's,
        with the agent's first action)."""
        xp = namespace(plant0)
        count = plant0.shape[0]
        zero = xp.zeros(count)
        y = xp.concat([plant0, xp.zeros((count, 2))], axis=1) if engine.servo else plant0
        hold = engine.measure(zero, y, Hold(None, None, Command(zero, zero)), xp.zeros(count, dtype=xp.int64))
        state = engine.controller.init(engine.observation(zero, y, hold))
        if engine.continuous:
            y, state = xp.concat([y, state[0]], axis=1), state[1]
        return y, hold._replace(state=state)

    def period(self, engine: _Engine, y, hold, failed, k):
        """``(y, hold, failed)`` one control period on from the start of period ``k`` (``(N,)`` ints): the
        controller sampled, then ``steps`` RK4 steps with the sensors' updates and the controller's
        samples when due; a boat whose state becomes non-finite is ``failed`` and frozen.  NumPy arrays
        loop in Python, N >= 2 boats' derivative through straight-line column code that the engines of
        every period share (:meth:`sailsim.sim.batch._Engine.use_columns`); JAX arrays in ``lax.fori_loop``
        with ``lax.cond`` (one step compiled, not ``steps``)."""
        xp = namespace(y)
        lax = None if xp is np else importlib.import_module("jax.lax")
        when = (lambda due, update, keep: update() if due else keep()) if lax is None else lax.cond
        first = k * self.steps  # the boats' fixed-step counts at the period's start
        y, hold = engine.sample(first * self.dt, y, hold)
        every_sensor, every_sample, steps = self.every_sensor, self.every_sample, self.steps

        def one(j, carry):
            y, hold, failed, t_failed = carry
            t = (first + j) * self.dt
            y, failed, t_failed = engine.advance(y, hold, failed, t_failed, t)
            if every_sensor:
                hold = when(j % every_sensor == 0,
                            lambda: engine.measure(t, y, hold, (first + j) // every_sensor), lambda: hold)
            if every_sample < steps:
                y, hold = when((j % every_sample == 0) & (j < steps), lambda: engine.sample(t, y, hold),
                               lambda: (y, hold))
            return y, hold, failed, t_failed

        carry = (y, hold, failed, xp.zeros(y.shape[0]))
        if lax is None:
            engine.use_columns(share=True)
            for j in range(1, steps + 1):
                carry = one(j, carry)
        else:
            carry = lax.fori_loop(1, steps + 1, one, carry)
        return carry[:3]


def _divisor(value: float, dt: float, steps: int, name: str) -> int:
    """``value`` (s) in steps of ``dt``, checked to divide the control period of ``steps`` steps."""
    count = _multiple(value, dt, name)
    if steps % count:
        raise ValueError(f"{name} = {value!r} s must divide the control period {steps * dt!r} s")
    return count

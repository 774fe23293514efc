"""The backstepping heading controller of section 4.1 (19)-(22), its rudder allocation, and its shell.

Kernels (pure, batch-first: every argument a float or a broadcastable array ``(...)``):

- :func:`backstepping`: ``u`` of (22) and ``c_hat_dot`` of (21) for the ideal plant (19)
  ``psi_ddot = u + c``, ``u = tau_r,3 / J33``;
- :func:`lyapunov`: the function ``V`` of section 4.1;
- :func:`rudder_allocation`: ``delta_r`` from ``u`` through ``asin(sat_1(.))``;
- :func:`heading_commands`: all of it from an observation and a heading target, with the sail rule.

:func:`heading_controller` builds the controller (interface of :mod:`sailsim.control.interface`) that
tracks the :class:`~sailsim.control.interface.HeadingCommand` of a heading-level controller (a timed
reference, the mission guidance, your own), continuous (:class:`ContinuousHeadingController`, the paper's
setting: ``c_hat`` integrated with the plant) or sampled (:class:`SampledHeadingController`).
Angles in rad, rates in rad/s, ``omega_3`` the body yaw rate ``r`` (observation ``r``).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any, NamedTuple

import numpy as np

from ..physics.frames import namespace
from . import allocation
from .interface import Command, HeadingCommand, is_continuous
from .sail import optimal_sail_angle_at

__all__ = ["Backstepping", "backstepping", "lyapunov", "rudder_allocation", "SPEED_FLOOR", "HeadingCommands",
           "heading_commands", "heading_controller", "ContinuousHeadingController",
           "SampledHeadingController"]

#: Speed through the water (m/s) below which :func:`rudder_allocation` uses this value instead: the
#: allocation then asks for ``|sat_1(.)| = 1`` (full rudder) for any ``|u| > J33^-1 lambda_r c1_r r_r 0.01``.
SPEED_FLOOR = 0.1


class Backstepping(NamedTuple):
    """What the law gives: control ``u`` (rad/s^2), ``c_hat_dot`` (rad/s^3) and ``omega_3d`` (rad/s)."""

    u: object
    c_hat_dot: object
    omega_3d: object


def backstepping(psi, omega_3, c_hat, psi_r, psi_r_dot, psi_r_ddot, k1, k2, k3, k4) -> Backstepping:
    """The law of section 4.1 on the error ``psi~ = psi - psi_r`` (only ``sin``, ``cos`` of it: no winding).

    ``omega_3d = -k1 sin(psi~) + psi_r_dot``;
    ``omega_3d_dot = -k1 cos(psi~) (omega_3 - psi_r_dot) + psi_r_ddot``;
    ``u = -k2 sin(psi~) - k3 (omega_3 - omega_3d) + omega_3d_dot - c_hat`` (22);
    ``c_hat_dot = k4 (omega_3 - omega_3d)`` (21), ``c_hat(0) = 0``.
    Gains ``k1, k3, k4`` in 1/s, ``k2`` in 1/s^2; ``c_hat`` estimates ``c`` of (19), rad/s^2.
    """
    xp = namespace(psi, omega_3, c_hat, psi_r)
    s, c = xp.sin(psi - psi_r), xp.cos(psi - psi_r)
    omega_3d = -k1 * s + psi_r_dot
    omega_3d_dot = -k1 * c * (omega_3 - psi_r_dot) + psi_r_ddot
    u = -k2 * s - k3 * (omega_3 - omega_3d) + omega_3d_dot - c_hat
    return Backstepping(u, k4 * (omega_3 - omega_3d), omega_3d)


def lyapunov(psi, omega_3, c_hat, c, psi_r, psi_r_dot, k1, k2, k4):
    """``V = 1 - cos(psi~) + (omega_3 - omega_3d)^2 / (2 k2) + (c - c_hat)^2 / (2 k2 k4)`` (section 4.1).

    Along (19) with constant ``c``, (21) and (22):
    ``V_dot = -k1 sin^2(psi~) - (k3/k2) (omega_3 - omega_3d)^2``.
    The paper prints the last weight as ``k2 / (2 k4)``; the cross terms ``(omega_3 - omega_3d)(c - c_hat)``
    of ``V_dot`` cancel only with ``1 / (2 k2 k4)``, used here.
    """
    xp = namespace(psi, omega_3, c_hat, c, psi_r)
    error = omega_3 - (-k1 * xp.sin(psi - psi_r) + psi_r_dot)
    return 1.0 - xp.cos(psi - psi_r) + error**2 / (2.0 * k2) + (c - c_hat) ** 2 / (2.0 * k2 * k4)


def rudder_allocation(u, speed, boat, rho_water, speed_floor=SPEED_FLOOR):
    """Rudder angle for the yaw control ``u`` (rad/s^2), and whether it saturates (section 4.1).

    ``delta_r = -1/2 asin(sat_1(J33 u / (lambda_r c1_r r_r |v|^2)))``, ``lambda_r = rho_water S_r / 2``,
    from ``tau_r,3 ~ -lambda_r c1_r r_r |v|^2 sin(2 delta_r)`` (no current, ``l_r << r_r``, small sway),
    then clipped to the rudder limit ``boat.limits.delta_r_max``.  ``speed`` is ``|v|`` (m/s), floored at
    ``speed_floor`` so that ``|v| -> 0`` never divides by zero.  Returns ``(delta_r, saturated)``:
    ``saturated`` is true where ``|J33 u / (...)| >= 1`` or the rudder limit is reached, i.e. where the
    rudder cannot give the torque asked (it loses authority as the speed falls).  A rudder whose
    coefficient model is not (11) is allocated numerically
    (:func:`sailsim.control.allocation.rudder_allocation`).
    """
    if boat.rudder.model != "paper":
        return allocation.rudder_allocation(u, speed, boat, rho_water, speed_floor)
    xp = namespace(u, speed)
    rudder = boat.rudder
    lam = 0.5 * rho_water * rudder.area
    demand = boat.hull.J33 * u / (lam * rudder.c1 * rudder.r * xp.maximum(speed, speed_floor) ** 2)
    delta_r = -0.5 * xp.asin(xp.clip(demand, -1.0, 1.0))
    limit = boat.limits.delta_r_max
    return xp.clip(delta_r, -limit, limit), (xp.abs(demand) >= 1.0) | (xp.abs(delta_r) >= limit)


class HeadingCommands(NamedTuple):
    """What :func:`heading_commands` gives: ``delta_s``, ``delta_r`` (rad), ``saturated`` (bool) and
    ``c_hat_dot`` (rad/s^3), each ``(N,)``."""

    delta_s: object
    delta_r: object
    saturated: object
    c_hat_dot: object


def heading_commands(gains, boat, environment, observation, target: HeadingCommand, c_hat) -> HeadingCommands:
    """Sail and rudder commands of the heading controller for N boats.

    ``gains`` a :class:`sailsim.scenario.HeadingControl` (``k1..k4`` and ``sail``, floats or ``(N,)``);
    ``observation`` an :class:`~sailsim.control.interface.Observation`; ``target`` the reference
    ``(psi_r, psi_r_dot, psi_r_ddot)`` (rad, rad/s, rad/s^2; its ``integrate`` is the caller's business);
    ``c_hat`` ``(N,)`` (rad/s^2).  The law reads ``psi`` and ``r`` (as ``omega_3``); the rudder allocation's
    ``|v|`` is the speed through the water ``stw``; the sail rule's apparent velocity, the paper's
    ``v_as = v - v_w``, is the opposite of the masthead's apparent wind (body frame, at G): it points along
    ``awa``, the angle that wind comes from.
    """
    o = observation
    xp = namespace(o.psi)
    law = backstepping(o.psi, o.r, c_hat, target.psi_ref, target.psi_ref_dot, target.psi_ref_ddot,
                       gains.k1, gains.k2, gains.k3, gains.k4)
    delta_r, saturated = rudder_allocation(law.u, o.stw, boat, environment.rho_water)
    if isinstance(gains.sail, str):  # "optimal"; else a fixed angle, a float or per-boat array
        delta_s = optimal_sail_angle_at(o.awa, boat.sail, environment.rho_air, boat.limits.delta_s_max)
    else:
        delta_s = gains.sail + xp.zeros_like(delta_r)
    return HeadingCommands(delta_s, delta_r, saturated, law.c_hat_dot)


def _common_period(a: float, b: float) -> float:
    """The largest period (s) of which ``a`` and ``b`` (s) are both multiples."""
    fa, fb = (Fraction(x).limit_denominator(10**6) for x in (a, b))
    common = Fraction(math.gcd(fa.numerator * fb.denominator, fb.numerator * fa.denominator),
                      fa.denominator * fb.denominator)
    if any(abs(round(x / common) * common - x) > 1e-9 * x for x in (a, b)):
        raise ValueError(f"sample periods {a!r} s and {b!r} s have no common multiple")
    return float(common)


def _per_boat(target: HeadingCommand, observation) -> HeadingCommand:
    """``target`` with every field ``(N,)``, so that a held target keeps its shape between samples."""
    xp = namespace(observation.psi)
    zero = xp.zeros_like(observation.psi)
    return HeadingCommand(*(xp.asarray(f) + zero for f in target[:3]),
                          (xp.asarray(target.integrate) != 0) | (zero > 0))


class _Tracker:
    """What both forms share: the gains, the boat, the reference and its target, the trajectory columns.

    The reference is a heading-level controller, either sampled (``period``, ``step``: its target is held
    between its samples) or a function of time (a ``flow`` without continuous states, such as
    :class:`sailsim.control.reference.TimedReference`: its target is read when needed)."""

    def __init__(self, gains, boat, environment, reference):
        self.gains, self.boat, self.environment, self.reference = gains, boat, environment, reference

    def breakpoints(self, t_final: float):
        return self.reference.breakpoints(t_final) if hasattr(self.reference, "breakpoints") else []

    def _start(self, observation):
        """``(reference state, target)`` before the first sample (the target: hold the current heading)."""
        reference = self.reference.init(observation)
        if is_continuous(self.reference) and reference[0].shape[-1]:
            raise ValueError("the heading controller's reference must be sampled or have no "
                             "continuous states")
        return reference, _per_boat(HeadingCommand(observation.psi), observation)

    def _target(self, reference, target, t, observation) -> HeadingCommand:
        """The target in force at ``t``: a continuous reference's value, else the held one."""
        if is_continuous(self.reference):
            return _per_boat(self.reference.flow(reference, t, observation)[1], observation)
        return target

    def _sample_reference(self, reference, target, t, observation):
        """The reference stepped at ``t`` (a continuous one is left as it is)."""
        if is_continuous(self.reference):
            return reference, target
        reference, target = self.reference.step(reference, t, observation)
        return reference, _per_boat(target, observation)

    def _columns(self, reference, target, c_hat, saturated, t, observation) -> dict:
        xp = namespace(observation.psi)
        columns = {"psi_ref": target.psi_ref, "c_hat": c_hat,
                   "rudder_saturated": xp.astype(saturated, xp.float64)}
        if hasattr(self.reference, "outputs"):
            columns.update(self.reference.outputs(reference, t, observation))
        return columns


class ContinuousHeadingController(_Tracker):
    """The continuous-time heading controller (the paper's setting): state ``(x, z)``, ``x = c_hat`` of
    (21) ``(N, 1)`` integrated with the plant, ``z = (reference state, held target)``.  Its period is the
    reference's; at each of the reference's samples a target that does not ``integrate`` resets ``c_hat``
    to 0, and its integration stops until one does."""

    def __init__(self, gains, boat, environment, reference):
        super().__init__(gains, boat, environment, reference)
        self.period = getattr(reference, "period", None)

    def init(self, observation):
        xp = namespace(observation.psi)
        return xp.zeros(observation.psi.shape + (1,)), self._start(observation)

    def flow(self, state, t, observation):
        xp = namespace(observation.psi)
        x, (reference, target) = state
        target = self._target(reference, target, t, observation)
        out = heading_commands(self.gains, self.boat, self.environment, observation, target, x[:, 0])
        return xp.where(target.integrate, out.c_hat_dot, 0.0)[:, None], Command(out.delta_s, out.delta_r)

    def step(self, state, t, observation):
        xp = namespace(observation.psi)
        x, (reference, target) = state
        reference, target = self._sample_reference(reference, target, t, observation)
        integrate = self._target(reference, target, t, observation).integrate
        return (xp.where(integrate[:, None], x, 0.0), (reference, target)), None

    def outputs(self, state, t, observation) -> dict:
        x, (reference, target) = state
        target = self._target(reference, target, t, observation)
        out = heading_commands(self.gains, self.boat, self.environment, observation, target, x[:, 0])
        return self._columns(reference, target, x[:, 0], out.saturated, t, observation)


class _Sampled(NamedTuple):
    """The sampled heading controller's state: ``count`` (its calls so far), the reference's state and
    held target, ``c_hat`` (rad/s^2) and ``c_hat_dot`` (rad/s^3) of its last sample, the held command and
    whether the rudder then saturated."""

    count: Any
    reference: Any
    target: HeadingCommand
    c_hat: Any
    c_hat_dot: Any
    command: Command
    saturated: Any


class SampledHeadingController(_Tracker):
    """The heading controller sampled every ``1 / gains.sampling`` s (zero-order hold): at each of its
    samples it integrates ``c_hat`` over the period just ended (forward Euler with the previous sample's
    ``c_hat_dot``) and computes ``delta_s, delta_r``.  A sampled reference is stepped at its own samples
    (first, when both fall together): this controller is called at the common period of the two."""

    def __init__(self, gains, boat, environment, reference):
        super().__init__(gains, boat, environment, reference)
        self.own_period = 1.0 / float(gains.sampling)
        self.period, self.every, self.every_reference = self.own_period, 1, 0
        if not is_continuous(reference) and reference.period is not None:
            self.period = _common_period(self.own_period, float(reference.period))
            self.every = round(self.own_period / self.period)
            self.every_reference = round(reference.period / self.period)

    def init(self, observation):
        xp = namespace(observation.psi)
        reference, target = self._start(observation)
        zero = xp.zeros_like(observation.psi)
        return _Sampled(xp.asarray(0), reference, target, zero, zero, Command(zero, zero), zero > 0)

    def step(self, state, t, observation):
        xp = namespace(observation.psi)
        due = state.count % max(self.every_reference, 1) == 0
        if not self.every_reference:
            due = due & (state.count == 0)  # a reference without a period samples at t = 0 only
        reference, target = _select(xp, due,
                                    self._sample_reference(state.reference, state.target, t, observation),
                                    (state.reference, state.target))
        target_now = self._target(reference, target, t, observation)
        c_hat = xp.where(target_now.integrate, state.c_hat + self.own_period * state.c_hat_dot, 0.0)
        out = heading_commands(self.gains, self.boat, self.environment, observation, target_now, c_hat)
        sampled = _Sampled(state.count + 1, reference, target, c_hat,
                           xp.where(target_now.integrate, out.c_hat_dot, 0.0),
                           Command(out.delta_s, out.delta_r), out.saturated)
        held = state._replace(count=state.count + 1, reference=reference, target=target)
        new = _select(xp, state.count % self.every == 0, sampled, held)
        return new, new.command

    def outputs(self, state, t, observation) -> dict:
        target = self._target(state.reference, state.target, t, observation)
        return self._columns(state.reference, target, state.c_hat, state.saturated, t, observation)


def _select(xp, condition, new, old):
    """``new`` where the scalar ``condition`` holds, else ``old``, leaf by leaf (nested tuples of arrays); a
    condition known now (a Python or NumPy bool, not a traced one) picks one of them whole."""
    if isinstance(condition, (bool, np.bool_)):
        return new if condition else old
    if new is None:
        return None
    if isinstance(new, tuple):
        items = [_select(xp, condition, a, b) for a, b in zip(new, old)]
        return type(new)(*items) if hasattr(new, "_fields") else tuple(items)
    return xp.where(condition, new, old)


def heading_controller(gains, boat, environment, reference):
    """The heading controller of ``gains`` (a :class:`sailsim.scenario.HeadingControl`: ``sampling`` says
    which form) for ``boat`` in ``environment``, tracking the heading-level controller ``reference``."""
    if gains.sampling == "continuous":
        return ContinuousHeadingController(gains, boat, environment, reference)
    return SampledHeadingController(gains, boat, environment, reference)

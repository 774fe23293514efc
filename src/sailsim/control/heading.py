"""The backstepping heading controller of section 4.1 (19)-(22), its rudder allocation, and its shell.

Kernels (pure, batch-first: every argument a float or a broadcastable array ``(...)``):

- :func:`backstepping`: ``u`` of (22) and ``c_hat_dot`` of (21) for the ideal plant (19)
  ``psi_ddot = u + c``, ``u = tau_r,3 / J33``;
- :func:`lyapunov`: the function ``V`` of section 4.1;
- :func:`rudder_allocation`: ``delta_r`` from ``u`` through ``asin(sat_1(.))``;
- :func:`heading_commands`: all of it from a plant state, with the sail rule (many boats at once).

:class:`HeadingController` is the shell :func:`sailsim.sim.simulate` drives, continuous or sampled.
Angles in rad, rates in rad/s, ``omega_3`` the body yaw rate ``r`` (state column ``"r"``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..models import get_model
from ..physics.frames import namespace, to_body, to_inertial, yawed
from .reference import heading_reference
from .sail import optimal_sail_angle

__all__ = ["Backstepping", "backstepping", "lyapunov", "rudder_allocation", "SPEED_FLOOR", "HeadingCommands",
           "heading_commands", "HeadingController"]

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

    Along (19) with constant ``c``, (21) and (22): ``V_dot = -k1 sin^2(psi~) - (k3/k2) (omega_3 - omega_3d)^2``.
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
    rudder cannot give the torque asked (it loses authority as the speed falls).
    """
    xp = namespace(u, speed)
    rudder = boat.rudder
    lam = 0.5 * rho_water * rudder.area
    demand = boat.hull.J33 * u / (lam * rudder.c1 * rudder.r * xp.maximum(speed, speed_floor) ** 2)
    delta_r = -0.5 * xp.asin(xp.clip(demand, -1.0, 1.0))
    limit = boat.limits.delta_r_max
    return xp.clip(delta_r, -limit, limit), (xp.abs(demand) >= 1.0) | (xp.abs(delta_r) >= limit)


class HeadingCommands(NamedTuple):
    """What :func:`heading_commands` gives: ``delta_s``, ``delta_r`` (rad), ``saturated`` (bool) and
    ``c_hat_dot`` (rad/s^3), each ``(...)``."""

    delta_s: object
    delta_r: object
    saturated: object
    c_hat_dot: object


def heading_commands(control, boat, environment, kinematics, wind, current, t, plant, c_hat,
                     reference=None) -> HeadingCommands:
    """Sail and rudder commands of the heading controller for plant states ``plant`` ``(..., n)`` at ``t`` (s).

    ``control`` a :class:`sailsim.scenario.HeadingControl`; ``kinematics`` the model's state -> (R, v,
    omega) map (:attr:`sailsim.models.Model.kinematics`); ``wind``, ``current`` inertial ``(3,)`` or
    ``(..., 3)`` (m/s); ``c_hat`` ``(...)`` (rad/s^2); ``reference`` ``(psi_r, psi_r_dot, psi_r_ddot)``
    (rad, rad/s, rad/s^2), by default ``control.reference`` at ``t``.  Uses ``psi``, ``r`` (as ``omega_3``) and the
    body velocity ``v``: the rudder allocation's ``|v|`` is the horizontal speed through the water
    ``|(R v - v_c)_1,2|`` (horizontal); the sail rule's apparent velocity is the paper's
    ``v_as = v - v_w`` taken at G (body frame), not at the sail's centre of effort.
    """
    xp = namespace(plant)
    psi_r, psi_r_dot, psi_r_ddot = heading_reference(control.reference, t) if reference is None else reference
    law = backstepping(plant[..., 2], plant[..., 5], c_hat, psi_r, psi_r_dot, psi_r_ddot,
                       control.k1, control.k2, control.k3, control.k4)
    kin = kinematics(plant)
    through_water = yawed(plant[..., 2], to_inertial(kin.R, kin.v) - current)
    speed = xp.sqrt(through_water[..., 0] ** 2 + through_water[..., 1] ** 2)
    delta_r, saturated = rudder_allocation(law.u, speed, boat, environment.rho_water)
    if isinstance(control.sail, str):  # "optimal"; else a fixed angle, a float or per-boat array
        delta_s = optimal_sail_angle(kin.v - to_body(kin.R, wind), boat.sail, environment.rho_air,
                                     boat.limits.delta_s_max)
    else:
        delta_s = control.sail + xp.zeros_like(delta_r)
    return HeadingCommands(delta_s, delta_r, saturated, law.c_hat_dot)


class _Held(NamedTuple):
    """The sampled controller's last sample: its time (s), ``c_hat`` (rad/s^2) and ``c_hat_dot``
    (rad/s^3), and the commands held until the next sample (rad, flag)."""

    t: float
    c_hat: float
    c_hat_dot: float
    delta_s: float
    delta_r: float
    saturated: bool


class _Memory(NamedTuple):
    """The controller's discrete memory: the reference generator's state, and the sampled mode's
    :class:`_Held` (None when continuous)."""

    reference: object
    held: _Held | None


def _on_grid(t: float, period: float | None) -> bool:
    """Whether ``t`` (s) is a multiple of ``period`` (s; None: never)."""
    return period is not None and abs(t / period - round(t / period)) < 1e-9


def _grid(period: float | None, t_final: float) -> np.ndarray:
    """The instants ``k period`` in ``[0, t_final)`` (s); none for ``period = None``."""
    return np.zeros(0) if period is None else period * np.arange(math.ceil(t_final / period - 1e-9))


class HeadingController:
    """The heading controller of :func:`heading_commands` for :func:`sailsim.sim.simulate`.

    Follows the protocol of :class:`sailsim.control.open_loop.OpenLoopController`.  Two modes:

    - ``sampling = "continuous"``: ``c_hat`` is a continuous state (``state_names = ("c_hat",)``)
      integrated with the plant by (21); the commands are computed from the current state at every call;
    - ``sampling = f`` (Hz): at each instant ``k / f`` the controller reads the plant, integrates
      ``c_hat`` over the period just ended (forward Euler, ``c_hat += c_hat_dot / f`` with the previous
      sample's ``c_hat_dot``), and computes ``delta_s, delta_r``, held until the next sample.

    The reference comes from a reference generator (protocol of
    :class:`sailsim.control.reference.TimedReference`): ``[control.reference]``, whose steps are
    breakpoints, or the mission guidance, stepped at its own sample instants.  While the generator says
    it is not ``estimating``, ``c_hat`` is held at 0 (sampled: from the next sample on).  Trajectory columns: ``psi_ref`` (rad),
    ``c_hat`` (rad/s^2), ``rudder_saturated`` (0 or 1), and the generator's.
    """

    def __init__(self, control, boat, environment, model: str, wind, current, reference):
        """``control`` a :class:`sailsim.scenario.HeadingControl`; ``wind``, ``current`` functions of
        ``t`` (s) giving inertial ``(3,)`` velocities (m/s, :mod:`sailsim.environment`); ``reference``
        a reference generator."""
        self.control, self.boat, self.environment = control, boat, environment
        self.kinematics = get_model(model).kinematics
        self.wind, self.current, self.reference = wind, current, reference
        self.sampled = control.sampling != "continuous"
        self.period = 1.0 / control.sampling if self.sampled else None
        self.state_names = () if self.sampled else ("c_hat",)

    def _commands(self, t, plant_state, c_hat, reference_state) -> HeadingCommands:
        return heading_commands(self.control, self.boat, self.environment, self.kinematics, self.wind(t),
                                self.current(t), t, plant_state, c_hat, self.reference.at(reference_state, t))

    def _hold(self, t, plant_state, c_hat, reference_state) -> _Held:
        out = self._commands(t, plant_state, c_hat, reference_state)
        c_hat_dot = float(out.c_hat_dot) if self.reference.estimating(reference_state) else 0.0
        return _Held(t, c_hat, c_hat_dot, float(out.delta_s), float(out.delta_r), bool(out.saturated))

    def initial(self, plant_state):
        reference = self.reference.initial(0.0, plant_state, self.wind(0.0), self.current(0.0))
        if not self.sampled:
            return np.zeros(1), _Memory(reference, None)
        return np.zeros(0), _Memory(reference, self._hold(0.0, plant_state, 0.0, reference))

    def sample_times(self, t_final: float):
        return np.unique(np.concatenate([_grid(self.reference.period, t_final), _grid(self.period, t_final)]))

    def breakpoints(self, t_final: float):
        return self.reference.breakpoints(t_final)

    def update(self, t, plant_state, state, memory):
        reference, held = memory
        if _on_grid(t, self.reference.period):
            reference = self.reference.step(reference, t, plant_state, self.wind(t), self.current(t))
        estimating = self.reference.estimating(reference)
        if not self.sampled:
            return (state if estimating else np.zeros(1)), _Memory(reference, None)
        if _on_grid(t, self.period):
            c_hat = held.c_hat + (t - held.t) * held.c_hat_dot if estimating else 0.0
            held = self._hold(t, plant_state, c_hat, reference)
        return state, _Memory(reference, held)

    def commands(self, t, plant_state, state, memory):
        if self.sampled:
            return memory.held.delta_s, memory.held.delta_r
        out = self._commands(t, plant_state, state[0], memory.reference)
        return float(out.delta_s), float(out.delta_r)

    def derivative(self, t, plant_state, state, memory):
        if self.sampled:
            return np.zeros(0)
        if not self.reference.estimating(memory.reference):
            return np.zeros(1)
        k = self.control
        law = backstepping(plant_state[2], plant_state[5], state[0], *self.reference.at(memory.reference, t),
                           k.k1, k.k2, k.k3, k.k4)
        return np.array([float(law.c_hat_dot)])

    def outputs(self, t, plant_state, state, memory):
        c_hat = memory.held.c_hat if self.sampled else state[0]
        if self.sampled:
            saturated = memory.held.saturated
        else:
            saturated = self._commands(t, plant_state, c_hat, memory.reference).saturated
        psi_ref = self.reference.at(memory.reference, t)[0]
        return {"psi_ref": float(psi_ref), "c_hat": float(c_hat), "rudder_saturated": float(saturated),
                **self.reference.outputs(memory.reference)}

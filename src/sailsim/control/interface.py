"""The controller interface: how every controller sees the boat and commands it, on every engine.

A controller is built once for N boats (its numbers floats, or ``(N,)`` arrays for per-boat values) and
is pure: its state is explicit, passed in and returned, never kept on the object.

``period``
    its sample period (s); ``None``: it samples only at ``t = 0`` (open loop, or a continuous-time
    controller without discrete updates).
``init(observation) -> state``
    its state before the first sample (any pytree of ``(N, ...)`` arrays, or None).
``step(state, t, observation) -> (state, command)``
    one sample, at ``t = 0, period, 2 period, ...`` (s); the engine clips the command to the actuators'
    travel and holds it until the next sample (zero-order hold).

The continuous-time form (the paper's setting, section 4.1) is the limit of a short period: a controller
that also has

``flow(state, t, observation) -> (x_dot, command)``
    has a state ``(x, z)``: ``x`` an ``(N, k)`` float array that every engine integrates with the plant
    (``x_dot`` its rate, ``(N, k)``) and ``z`` anything else.  Its command is the one ``flow`` gives, at
    every evaluation of the dynamics; ``step`` (optional for it) runs at the sample instants and only
    updates the state (it may reset ``x`` or change ``z``; its command is not used).

Two optional methods: ``breakpoints(t_final)``, instants (s) where a continuous-time controller's command
jumps (the variable-step engine stops there), and ``outputs(state, t, observation)``, a dict of extra
trajectory columns (``(N,)`` arrays, SI units).

The observation (:class:`Observation`) is what the boat measures, batch-first, through the ``[sensors]``
model when there is one; the command is a :class:`Command` of sail and rudder angles, or, for a
heading-level controller (a reference, the mission guidance), a :class:`HeadingCommand` that
:class:`sailsim.control.heading.HeadingController` tracks.  Write a controller with the array namespace of
its observation (``namespace(observation.psi)``, :func:`sailsim.physics.frames.namespace`) and ``where``
instead of ``if`` on values, and the same code runs on the scipy path (N = 1), the batched NumPy engine
and under ``jax.jit``.  A PD heading hold::

    import math
    import sailsim
    from sailsim.control import Command
    from sailsim.physics.frames import wrap_angle

    class PDHeading:
        period = 0.1                              # s: sampled at 10 Hz
        def __init__(self, psi_ref, kp=1.5, kd=0.5, delta_s=-0.8):
            self.psi_ref, self.kp, self.kd, self.delta_s = psi_ref, kp, kd, delta_s
        def init(self, observation):
            return None                           # no state
        def step(self, state, t, observation):    # positive rudder turns to starboard (clockwise)
            error = wrap_angle(observation.psi - self.psi_ref)
            return state, Command(self.delta_s, self.kp * error + self.kd * observation.r)

    result = sailsim.simulate(scenario, controller=PDHeading(math.pi / 2))
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Protocol

__all__ = ["Observation", "Command", "HeadingCommand", "Controller", "is_continuous", "sample_grid",
           "check_command"]


class Observation(NamedTuple):
    """What a controller sees of N boats, each field ``(N,)``; SI units, rad, inertial frame North-West-Up.

    - ``t``: the time of the measurement (s);
    - ``x``, ``y``: position of G, North and West (m);
    - ``psi``: heading (rad, counter-clockwise from North); ``phi``, ``theta``: heel and pitch (rad; 0 in
      the models without them);
    - ``u``, ``v``: surge and sway (m/s; the paper's ``V_long, V_lat`` in the 3/4-DOF models, body
      velocities in the 6-DOF one); ``r``: yaw rate (rad/s, the body's ``omega_3``);
    - ``stw``: horizontal speed through the water (m/s, a log's reading); ``sog``, ``cog``: speed (m/s) and
      course (rad, measured like ``psi``) over ground;
    - ``aws``, ``awa``: apparent wind at the masthead, in the boat's own (heeled) frame: speed (m/s) and
      the angle it comes from, off the bow, positive to port (rad);
    - ``tws``, ``twd``: true wind at the boat: speed (m/s) and where it comes from, measured like ``psi``.
    """

    t: Any
    x: Any
    y: Any
    psi: Any
    phi: Any
    theta: Any
    u: Any
    v: Any
    r: Any
    stw: Any
    sog: Any
    cog: Any
    aws: Any
    awa: Any
    tws: Any
    twd: Any


class Command(NamedTuple):
    """Sail and rudder angles ``delta_s``, ``delta_r`` (rad, ``(N,)`` or scalars), before saturation."""

    delta_s: Any
    delta_r: Any


class HeadingCommand(NamedTuple):
    """A heading-level command: the reference ``psi_ref`` (rad) and its rates (rad/s, rad/s^2), each
    ``(N,)`` or a scalar; ``integrate`` (bool) says whether the tracker's disturbance estimate may run (a
    mission holds it at 0 while the boat recovers from irons)."""

    psi_ref: Any
    psi_ref_dot: Any = 0.0
    psi_ref_ddot: Any = 0.0
    integrate: Any = True


class Controller(Protocol):
    """The protocol of the module docstring (``flow``, ``breakpoints`` and ``outputs`` optional)."""

    period: float | None

    def init(self, observation: Observation) -> Any:
        """The state before the first sample."""

    def step(self, state, t, observation: Observation) -> tuple[Any, Any]:
        """``(state, command)`` at the sample time ``t`` (s)."""


def is_continuous(controller) -> bool:
    """Whether ``controller`` has the continuous-time form (a ``flow``)."""
    return hasattr(controller, "flow")


def sample_grid(period: float | None, t_final: float):
    """The sample instants ``k period`` in ``[0, t_final)`` (s): ``[0]`` alone for ``period = None``."""
    if period is None:
        return [0.0]
    return [k * period for k in range(math.ceil(t_final / period - 1e-9))]


def check_command(command, controller, t) -> None:
    """An :class:`sailsim.io.InputError` if a controller's command at ``t`` (s) is not finite
    (NumPy values)."""
    import numpy as np

    from ..io import InputError

    for name, value in zip(command._fields, command):
        values = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(values)):
            bad = values[~np.isfinite(values)].flat[0] if values.ndim else float(values)
            raise InputError(f"controller {type(controller).__name__}", f"command.{name}", float(bad),
                             f"a finite number (rad), at t = {float(t):.6g} s")

"""The closed loop that every engine runs: plant, actuators, sensors and controller, one implementation.

:class:`Loop` holds one run's configuration (model, boat, environment, wind and current, controller,
actuators, sensors) and its pure, namespace-generic pieces.  The scipy driver of one boat
(:func:`sailsim.sim.simulate`), the fixed-step NumPy driver of N boats (:func:`sailsim.sim.simulate_batch`)
and its JAX compilation call the same pieces, so actuators, the zero-order hold, sensors and recording
are written once.

The integrated state ``y`` is ``(N, m)``: the model's plant states, then the servo angles ``delta_s,
delta_r`` (``[actuators] kind = "servo"`` only), then the controller's continuous states ``x`` (its
continuous-time form only, :mod:`sailsim.control.interface`).  Between samples the loop carries a
:class:`Hold`: the last measurement (with ``[sensors]``), the controller's state (for a continuous-time
controller its ``z`` part; ``x`` lives in ``y``) and its last command, clipped to the actuators' travel.
At a sample instant the sensors are read first (:meth:`Loop.measure`), then the controller steps
(:meth:`Loop.sample`); the hold is right-continuous (a row at a sample time shows the new command).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..control.interface import Command, is_continuous
from ..models import Inputs, get_model
from ..models.actuators import saturate, servo_rate
from ..physics.frames import Vector, namespace, vector
from ..physics.memo import by_identity
from .sensors import measure, observe

__all__ = ["EVENTS", "FlowsAt", "Hold", "Loop", "at", "flow_at", "event_message", "join"]


#: The physical ends of a run (:meth:`Loop.event`), by code.
EVENTS = {1: "capsized", 2: "driven astern"}


def event_message(code: int, t: float, y, loop) -> str:
    """What event ``code`` of the state ``y`` ``(m,)`` at ``t`` (s) says, in one line."""
    limits, names = loop.boat.limits, loop.model.state_names
    if code == 1:
        heel = math.degrees(abs(float(y[names.index("phi")])))
        return (f"capsized at t = {t:.6g} s: heel {heel:.0f} deg, at or past the "
                f"{math.degrees(limits.capsize_heel):.0f} deg of [boat.limits] capsize_heel")
    return (f"driven astern at t = {t:.6g} s: sternway {-float(y[3]):.3g} m/s, faster than the "
            f"{limits.sternway_max:g} m/s of [boat.limits] sternway_max (the model covers headway)")


class Hold(NamedTuple):
    """What the loop holds between samples: ``observation`` (the last measurement; None without
    sensors), the controller's ``state`` and its last ``command`` (clipped, ``(N,)`` angles, rad)."""

    observation: Any
    state: Any
    command: Command


def join(parts):
    """Arrays ``(N, k_i)`` side by side, ``(N, sum k_i)``: ``xp.concat(parts, axis=1)``, with each column of a
    NumPy result contiguous, the layout of :func:`sailsim.physics.frames.stack` (the models' rates): the
    engines' sums of states and rates then never mix layouts, which costs NumPy a strided pass each."""
    xp = namespace(*parts)
    if xp is not np:
        return xp.concat(parts, axis=1)
    out = np.empty((sum(p.shape[1] for p in parts), parts[0].shape[0]))
    start = 0
    for p in parts:
        out[start:start + p.shape[1]] = p.T
        start += p.shape[1]
    return out.T


def at(velocity, t):
    """A wind or current at ``t`` (s): the array itself, or the function's value."""
    return velocity(t) if callable(velocity) else velocity


def _read_only(velocity):
    """A wind or current: a NumPy array as a read-only copy (the loop's own, whose components
    :func:`flow_at` makes once), a function or another namespace's array as it is."""
    if type(velocity) is not np.ndarray:
        return velocity
    velocity = np.array(velocity, dtype=float)
    velocity.flags.writeable = False
    return velocity


@by_identity(maxsize=8)
def _components(velocity: np.ndarray) -> Vector:
    """A velocity constant in time, ``(3,)`` or ``(N, 3)`` (m/s, read-only), as a :class:`Vector` of
    contiguous read-only components; a component that is zero for every boat is the structural zero
    ``0.0``."""
    return Vector(*(0.0 if not np.any(c) else _read_only(c) for c in vector(velocity)))


def flow_at(velocity, t) -> Vector:
    """A wind or current at ``t`` (s) as a :class:`Vector`, as the kernels take it (:func:`at`; a NumPy
    array's components made once, by :func:`_components`)."""
    if type(velocity) is np.ndarray:
        return _components(velocity)
    return vector(at(velocity, t))


class FlowsAt:
    """The wind and current of ``loop`` at ``t`` (s) where they vary in time, as the kernels take them
    (:func:`flow_at`), None where they are constant; the last time's kept (they are pure functions of the
    time): RK4's second and third stages share a time, as do a step's last stage and the next step's first,
    so a fixed-step engine evaluates them half as often.  ``t`` may be ``(N,)`` (boats of their own clocks,
    as a learning environment's)."""

    def __init__(self, loop, skip=(False, False)):
        """``skip``: for the wind and the current, whether to leave it out (None) even where it varies."""
        self.velocities = (loop.wind, loop.current)
        self.varies = tuple(callable(v) and not left for v, left in zip(self.velocities, skip))
        self.last = (None, None)  # the time and the flows at it, replaced whole (one tuple)

    def __call__(self, t) -> list:
        last = self.last
        if type(t) is np.ndarray or type(last[0]) is np.ndarray:
            if type(t) is type(last[0]) and t.shape == last[0].shape and np.array_equal(t, last[0]):
                return last[1]
        elif last[0] == t:
            return last[1]
        flows = [flow_at(v, t) if varies else None for v, varies in zip(self.velocities, self.varies)]
        self.last = (t, flows)
        return flows


class Loop:
    """One run's closed loop (module docstring).

    ``model`` a :class:`sailsim.models.Model` or its name; ``boat`` (fields floats or per-boat arrays),
    ``environment``; ``wind``, ``current``: inertial velocities (m/s), ``(3,)`` or ``(N, 3)`` arrays or
    functions of ``t`` (s) returning them; ``controller`` of the interface of
    :mod:`sailsim.control.interface`; ``actuators`` None or a :class:`sailsim.scenario.Actuators`;
    ``sensors`` None or a :class:`sailsim.scenario.Sensors`; ``exact`` the exact foil force (1) or (12).
    ``check`` makes the loop raise :class:`sailsim.io.InputError` on a non-finite command (NumPy values).
    """

    def __init__(self, model, boat, environment, wind, current, controller, *, actuators=None, sensors=None,
                 exact: bool = True, check: bool = True):
        self.model = get_model(model) if isinstance(model, str) else model
        self.n = len(self.model.state_names)
        self.servo = actuators is not None and actuators.kind == "servo"
        self.fixed = self.n + (2 if self.servo else 0)  # columns of y before the controller's x
        self.boat, self.environment = boat, environment
        self.wind, self.current = (_read_only(v) for v in (wind, current))
        self.controller, self.actuators, self.sensors, self.exact = controller, actuators, sensors, exact
        self.continuous = is_continuous(controller)
        self.check = check

    # ------------------------------------------------------------------------------------ observation

    def observe(self, t, y):
        """The exact observation of ``y`` at ``t`` (s)."""
        return observe(self.model, y[:, :self.n], t, flow_at(self.wind, t), flow_at(self.current, t))

    def observation(self, t, y, hold: Hold):
        """What the controller sees at ``t``: the held measurement with sensors, else the exact state."""
        return hold.observation if self.sensors is not None else self.observe(t, y)

    def measure(self, t, y, hold: Hold, k) -> Hold:
        """The hold with the sensors' update ``k`` at ``t`` (s) (unchanged without sensors)."""
        if self.sensors is None:
            return hold
        return hold._replace(observation=measure(self.sensors, self.observe(t, y), k))

    # --------------------------------------------------------------------------------- controller

    def _state(self, y, hold: Hold):
        return (y[:, self.fixed:], hold.state) if self.continuous else hold.state

    def clip(self, command, y) -> Command:
        """The controller's command as ``(N,)`` angles (the namespace of ``y``, ``(N, m)``) within the
        actuators' travel (rad)."""
        if not isinstance(command, Command):
            raise TypeError(f"controller {type(self.controller).__name__} "
                            f"commanded {type(command).__name__}: "
                            "expected a sailsim.control.Command (a heading-level controller's HeadingCommand "
                            "is tracked by sailsim.control.heading_controller)")
        xp = namespace(y)
        limits = self.boat.limits
        return Command(*(xp.broadcast_to(saturate(xp.asarray(a, dtype=xp.float64), limit), (y.shape[0],))
                         for a, limit in ((command.delta_s, limits.delta_s_max),
                                          (command.delta_r, limits.delta_r_max))))

    def _checked(self, command: Command, t) -> Command:
        if self.check:
            from ..control.interface import check_command

            check_command(command, self.controller, t)
        return command

    def start(self, plant0, angles0=None):
        """``(y, hold)`` at ``t = 0`` from plant states ``(N, n)``: sensors read, controller initialised and
        sampled.  Servo angles start at ``angles0`` ``(N, 2)`` (rad), or at the first commands if None."""
        xp = namespace(plant0)
        count = plant0.shape[0]
        zero = xp.zeros(count)
        servo = [] if not self.servo else [xp.zeros((count, 2)) if angles0 is None else angles0]
        y = join([plant0, *servo])
        hold = self.measure(0.0, y, Hold(None, None, Command(zero, zero)), 0)
        state = self.controller.init(self.observation(0.0, y, hold))
        if self.continuous:
            y, state = join([y, state[0]]), state[1]
        y, hold = self.sample(0.0, y, hold._replace(state=state))
        if self.servo and angles0 is None:
            command = self.command(0.0, y, hold)
            y = join([y[:, :self.n], command.delta_s[:, None], command.delta_r[:, None], y[:, self.fixed:]])
        return y, hold

    def sample(self, t, y, hold: Hold):
        """``(y, hold)`` after the controller's sample at ``t`` (s) (a continuous-time controller's ``x``
        may jump)."""
        observation = self.observation(t, y, hold)
        if self.continuous:
            if not hasattr(self.controller, "step"):
                return y, hold
            (x, z), _ = self.controller.step(self._state(y, hold), t, observation)
            return join([y[:, :self.fixed], x]), hold._replace(state=z)
        state, command = self.controller.step(hold.state, t, observation)
        return y, hold._replace(state=state, command=self._checked(self.clip(command, y), t))

    def command(self, t, y, hold: Hold, observation=None) -> Command:
        """The command in force at ``t`` (s): a continuous-time controller's flow (at ``observation``, by
        default the controller's at ``t``), else the held one."""
        if not self.continuous:
            return hold.command
        observation = self.observation(t, y, hold) if observation is None else observation
        _, command = self.controller.flow(self._state(y, hold), t, observation)
        return self._checked(self.clip(command, y), t)

    # --------------------------------------------------------------------------------------- plant

    def angles(self, t, y, hold: Hold, observation=None):
        """The actual sail and rudder angles ``(N,)`` (rad) at ``t``: the servo states or the command."""
        if self.servo:
            return y[:, self.n], y[:, self.n + 1]
        command = self.command(t, y, hold, observation)
        return command.delta_s, command.delta_r

    def derivative(self, t, y, hold: Hold):
        """``y_dot`` ``(N, m)`` at the time ``t`` (s)."""
        return self.rates(t, y, hold)[0]

    def rates(self, t, y, hold: Hold):
        """``(y_dot, command)`` at the time ``t`` (s): ``y_dot`` ``(N, m)`` and the command in force (clipped,
        the servos' targets with ``[actuators] kind = "servo"``)."""
        n, parts = self.n, []
        if self.continuous:
            x_dot, command = self.controller.flow(self._state(y, hold), t, self.observation(t, y, hold))
            command = self._checked(self.clip(command, y), t)
        else:
            command = hold.command
        if self.servo:
            act = self.actuators
            rate_s = servo_rate(y[:, n], command.delta_s, act.sail_time_constant, act.sail_rate_max)
            rate_r = servo_rate(y[:, n + 1], command.delta_r, act.rudder_time_constant, act.rudder_rate_max)
            inputs = Inputs(y[:, n], y[:, n + 1], rate_s, rate_r)
            parts = [rate_s[:, None], rate_r[:, None]]
        else:
            inputs = Inputs(command.delta_s, command.delta_r)
        plant_dot = self.model.rhs(y[:, :n], inputs, self.boat, self.environment, flow_at(self.wind, t),
                                   flow_at(self.current, t), self.exact)
        if self.continuous:
            parts.append(x_dot)
        return (join([plant_dot, *parts]) if parts else plant_dot), command

    def event(self, y):
        """Per boat ``(N,)``, the physical end that ``y`` has reached: 0 none, else a code of :data:`EVENTS`
        (capsized: ``|phi|`` at or past ``boat.limits.capsize_heel``; driven astern: surge below
        ``-boat.limits.sternway_max``)."""
        xp = namespace(y)
        names, limits = self.model.state_names, self.boat.limits
        code = xp.where(y[:, 3] < -limits.sternway_max, 2, 0)
        if "phi" in names:
            code = xp.where(xp.abs(y[:, names.index("phi")]) >= limits.capsize_heel, 1, code)
        return code

    # ------------------------------------------------------------------------------------ recording

    def outputs(self, t, y, hold: Hold, observation=None) -> dict:
        """The controller's extra trajectory columns at ``t`` (s), each ``(N,)``."""
        if not hasattr(self.controller, "outputs"):
            return {}
        observation = self.observation(t, y, hold) if observation is None else observation
        return dict(self.controller.outputs(self._state(y, hold), t, observation))

    def row(self, t, y, hold: Hold):
        """What a trajectory row records at ``t`` (s): plant states ``(N, n)``, actual angles ``(N, 2)``
        and the controller's outputs, a dict of ``(N,)`` (the controller's observation made once for both)."""
        xp = namespace(y)
        needed = (self.continuous and not self.servo) or hasattr(self.controller, "outputs")
        observation = self.observation(t, y, hold) if needed else None
        return (y[:, :self.n], xp.stack(self.angles(t, y, hold, observation), axis=1),
                self.outputs(t, y, hold, observation))

"""Commands from the wire: the controller that a program in the loop steers (``sailsim serve``), and its
replay (``[control] mode = "replay"``, :class:`sailsim.scenario.Replay`).

A command is a heading target or sail and rudder angles.  :class:`RemoteController` keeps in its explicit
state the last command taken and its arrival time.  A program puts a received command in between two
samples (:meth:`RemoteController.receive`); it takes effect at the next sample and is held until the
next command (zero-order hold).  Before the first command, and while the last one is older than
``stale_after`` (s), the scenario's own controller (the fallback) steers.  A replay is the same
controller given the commands as a schedule (the sample instant each took effect at): it samples at the
same instants and takes the same commands there, so it reproduces the served run.

A heading target is a :class:`~sailsim.control.interface.HeadingCommand` for the heading controller of
section 4.1 (:func:`sailsim.control.heading.heading_controller`).  When the scenario's own controller is
a heading controller, the target overrides its reference (:func:`overridable`: the timed reference or
the mission guidance goes on underneath), so the same controller steers on, its disturbance estimate
``c_hat`` included: a commanded step is the scenario's step response.  Otherwise a heading controller of
the paper's gains (:class:`sailsim.scenario.HeadingControl`) tracks the targets (:class:`Inbox`), its
columns written with the prefix ``remote_``, its ``c_hat`` from 0 when it first steers.  Angles are
held as they are, within the actuators' travel.

Who steers (state ``mode``, trajectory column ``remote``): 0 the fallback, 1 a heading target, 2 angles
(:data:`MODES`).  Only the controller that steers is sampled and has its continuous states integrated;
the other is frozen.  One boat (N = 1: the scipy path, or the compiled one of :mod:`sailsim.sim.jax_single`,
which traces this controller).  Every choice on the state (who steers, whether a part's sample is due,
which schedule entries are due) is a ``where`` of the array namespace; on NumPy arrays, whose values are
known, only the branch chosen is evaluated (:func:`_when`): the same numbers, and the other part is not
computed at all (about half the cost of a real-time run on the scipy path).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..physics.frames import namespace
from ..scenario import HeadingControl
from .heading import _common_period, _select, heading_controller
from .interface import Command, HeadingCommand, is_continuous

__all__ = [
    "FALLBACK",
    "HEADING",
    "ANGLES",
    "MODES",
    "Message",
    "message",
    "Inbox",
    "Override",
    "ContinuousOverride",
    "overridable",
    "Remote",
    "RemoteController",
    "ContinuousRemoteController",
    "remote_controller",
]

FALLBACK, HEADING, ANGLES = range(3)
#: Mode code -> name (a message's ``kind`` uses the same codes, 0 meaning no message).
MODES = ("fallback", "heading", "angles")


class Message(NamedTuple):
    """A command as the controller holds it, each field ``(N,)``: ``kind`` (0 none, 1 :data:`HEADING`,
    2 :data:`ANGLES`), ``psi_ref`` (rad, a heading target), ``delta_s``, ``delta_r`` (rad, angles) and its
    ``arrival`` (s; ``-inf`` for none)."""

    kind: Any
    psi_ref: Any
    delta_s: Any
    delta_r: Any
    arrival: Any


def message(kind: str, values, arrival: float) -> Message:
    """One boat's :class:`Message` of ``kind`` ``"heading"`` (``values = (psi_ref, 0)``) or ``"angles"``
    (``values = (delta_s, delta_r)``), rad, arrived at ``arrival`` (s): a replay entry's form."""
    import numpy as np

    a, b = (np.array([float(v)]) for v in values)
    zero, arrived = np.zeros(1), np.array([float(arrival)])
    if kind == "heading":
        return Message(np.array([HEADING]), a, zero, zero, arrived)
    return Message(np.array([ANGLES]), zero, a, b, arrived)


def _none(observation) -> Message:
    xp = namespace(observation.psi)
    zero = xp.zeros_like(observation.psi)
    return Message(xp.astype(zero, xp.int64), zero, zero, zero, zero - math.inf)


def _take(held: Message, new: Message) -> Message:
    """``new`` where it is a message (``kind > 0``), else ``held``."""
    xp = namespace(held.psi_ref)
    return Message(*(xp.where(new.kind > 0, n, h) for n, h in zip(new, held)))


def _when(xp, condition, chosen, otherwise):
    """``chosen()`` where the scalar ``condition`` holds, else ``otherwise()`` (nested tuples of arrays of
    the same structure): a condition known now (a Python or NumPy bool) evaluates only the one it picks; a
    traced one (JAX) evaluates both and selects leaf by leaf (:func:`sailsim.control.heading._select`)."""
    if isinstance(condition, (bool, np.bool_)):
        return chosen() if condition else otherwise()
    return _select(xp, condition, chosen(), otherwise())


# ----------------------------------------------------------------------------------- heading targets


class _Target(NamedTuple):
    """The remote heading target, part of a reference's state: ``active`` (bool ``(N,)``: it overrides)
    and ``psi_ref`` ``(N,)`` (rad).  :class:`RemoteController` sets it before each sample."""

    active: Any
    psi_ref: Any


def _start_target(observation) -> _Target:
    return _Target(observation.psi != observation.psi, observation.psi)  # inactive; hold the heading


def _retarget(tree, target):
    """``tree`` (a controller's state: nested tuples) with its :class:`_Target` replaced by
    ``target(old)``."""
    if isinstance(tree, _Target):
        return target(tree)
    if isinstance(tree, tuple):
        items = [_retarget(item, target) for item in tree]
        return type(tree)(*items) if hasattr(tree, "_fields") else tuple(items)
    return tree


def _override(target: _Target, command: HeadingCommand) -> HeadingCommand:
    """The remote target where it is active, else the reference's ``command`` (fields ``(N,)``)."""
    xp = namespace(target.psi_ref)
    zero = xp.zeros_like(target.psi_ref)
    return HeadingCommand(
        xp.where(target.active, target.psi_ref, command.psi_ref + zero),
        xp.where(target.active, 0.0, command.psi_ref_dot + zero),
        xp.where(target.active, 0.0, command.psi_ref_ddot + zero),
        target.active | (xp.asarray(command.integrate) != 0),
    )


class Inbox:
    """A heading-level controller that commands the remote target in its state (:class:`_Target`),
    sampled every ``period`` (s): what the tracker of a scenario without a heading controller follows."""

    def __init__(self, period: float):
        self.period = period

    def init(self, observation):
        return _start_target(observation)

    def step(self, state, t, observation):
        return state, HeadingCommand(state.psi_ref)


class Override:
    """A sampled heading-level ``reference`` (the mission guidance) under the remote target: sampled every
    ``period`` (s, the common period of ``command_period`` and the reference's), it steps the reference
    at the reference's own samples and commands the remote target while it is active.  State:
    ``(count, target, reference's state, reference's held command)``."""

    def __init__(self, reference, command_period: float):
        self.reference = reference
        self.period = _common_period(float(command_period), float(reference.period))
        self.every = round(float(reference.period) / self.period)

    def init(self, observation):
        held = HeadingCommand(observation.psi)
        return 0, _start_target(observation), self.reference.init(observation), held

    def step(self, state, t, observation):
        count, target, inner, held = state
        xp = namespace(observation.psi)
        inner, held = _when(xp, count % self.every == 0, lambda: self.reference.step(inner, t, observation),
                            lambda: (inner, held))
        return (count + 1, target, inner, held), _override(target, held)

    def outputs(self, state, t, observation) -> dict:
        if not hasattr(self.reference, "outputs"):
            return {}
        return dict(self.reference.outputs(state[2], t, observation))


class ContinuousOverride:
    """A heading-level ``reference`` that is a function of time (the continuous-time form without
    continuous states: :class:`sailsim.control.reference.TimedReference`) under the remote target.
    State: ``(x, (target, reference's z))``, ``x`` of shape ``(N, 0)``."""

    period = None

    def __init__(self, reference):
        self.reference = reference

    def init(self, observation):
        x, z = self.reference.init(observation)
        return x, (_start_target(observation), z)

    def flow(self, state, t, observation):
        x, (target, z) = state
        rate, command = self.reference.flow((x, z), t, observation)
        return rate, _override(target, command)

    def breakpoints(self, t_final: float):
        return self.reference.breakpoints(t_final) if hasattr(self.reference, "breakpoints") else []


def overridable(reference, command_period: float):
    """``reference`` (a heading controller's) with the remote target over it."""
    return ContinuousOverride(reference) if is_continuous(reference) else Override(reference, command_period)


# ----------------------------------------------------------------------------------- the controller


class Remote(NamedTuple):
    """The remote controller's state (a continuous-time one's ``z`` part): ``count`` of samples so far,
    ``mode`` that steers ``(N,)``, the ``active`` command and the ``pending`` one (received, taken at the
    next sample), how many schedule entries are ``consumed`` (``count`` and ``consumed`` integer scalars),
    the fallback's and the tracker's states (``z`` parts) and held commands."""

    count: Any
    mode: Any
    active: Message
    pending: Message
    consumed: Any
    fallback: Any
    tracker: Any
    fallback_command: Command
    tracker_command: Command


def _no_states(observation):
    """No continuous states: ``(N, 0)``."""
    return namespace(observation.psi).zeros(observation.psi.shape + (0,))


class _Part:
    """A controller inside the remote one (None: none), sampled every ``every`` of its samples (None:
    at the first only)."""

    def __init__(self, controller, period: float):
        self.controller = controller
        self.continuous = controller is not None and is_continuous(controller)
        self.every = (
            None
            if controller is None or controller.period is None
            else round(float(controller.period) / period)
        )

    def start(self, observation):
        """``(x, z)`` of its initial state (``x`` of shape ``(N, 0)`` for a sampled one)."""
        if self.controller is None:
            return _no_states(observation), None
        state = self.controller.init(observation)
        return state if self.continuous else (_no_states(observation), state)

    def sample(self, count, x, z, command, t, observation):
        """``(x, z, command)`` after its sample at ``t`` if its ``count``-th is due, else as they were."""
        xp = namespace(observation.psi)
        due = count == 0 if self.every is None else count % self.every == 0
        return _when(xp, due, lambda: self._sampled(x, z, command, t, observation), lambda: (x, z, command))

    def _sampled(self, x, z, command, t, observation):
        if self.continuous:
            if hasattr(self.controller, "step"):
                (x, z), _ = self.controller.step((x, z), t, observation)
            return x, z, command
        xp = namespace(observation.psi)
        z, sampled = self.controller.step(z, t, observation)
        zero = xp.zeros_like(observation.psi)
        return x, z, Command(*(xp.asarray(a, dtype=xp.float64) + zero for a in sampled))

    def flow(self, x, z, command, t, observation):
        """``(x_dot, command)``: a continuous one's flow, else no rates and its held command."""
        if not self.continuous:
            return x, command
        rate, flowed = self.controller.flow((x, z), t, observation)
        zero = namespace(observation.psi).zeros_like(observation.psi)
        return rate, Command(*(a + zero for a in flowed))

    def outputs(self, x, z, t, observation) -> dict:
        if not hasattr(self.controller, "outputs"):
            return {}
        return dict(self.controller.outputs((x, z) if self.continuous else z, t, observation))


class RemoteController:
    """The controller of commands from the wire (module docstring), sampled every ``period`` (s): the
    common period of ``command_period`` (s) and the ``fallback``'s and the ``tracker``'s periods.

    ``fallback``: any controller of :mod:`sailsim.control.interface`; heading targets retarget its
    :class:`Override` (or :class:`ContinuousOverride`) when ``tracker`` is None, else ``tracker`` (a heading
    controller following an :class:`Inbox`) steers them; ``stale_after`` (s); ``schedule``: ``(time,
    Message)`` pairs, times non-decreasing (s), each message taken at the first sample at or after its
    time (a replay).
    """

    def __init__(self, fallback, tracker, command_period: float, stale_after: float, schedule=()):
        period = float(command_period)
        for part in (fallback, tracker):
            if part is not None and part.period is not None:
                period = _common_period(period, float(part.period))
        self.period, self.stale_after, schedule = period, float(stale_after), tuple(schedule)
        # the schedule as arrays (K,): the entries' times (s) and their messages (None: no schedule)
        self.times = np.array([float(time) for time, _ in schedule])
        self.entries = Message(*map(np.concatenate, zip(*(m for _, m in schedule)))) if schedule else None
        self.fallback, self.tracker = _Part(fallback, period), _Part(tracker, period)
        self.split = 0  # where the fallback's continuous states end in x: set by init (a shape)

    def breakpoints(self, t_final: float):
        return getattr(self.fallback.controller, "breakpoints", lambda _: [])(t_final)

    def receive(self, state: Remote, command: Message) -> Remote:
        """The state with ``command`` pending: taken at the next sample (a later one replaces it)."""
        return state._replace(pending=_take(state.pending, command))

    def _steering(self, mode):
        """Whether the fallback steers in ``mode`` ``(1,)``, and whether the tracker does (scalar bools;
        neither: held angles)."""
        code = mode[0]
        if self.tracker.controller is None:  # the fallback's reference takes the heading targets
            return (code == FALLBACK) | (code == HEADING), False
        return code == FALLBACK, code == HEADING

    def _steered(self, xp, mode, fallback, tracker, angles):
        """What the thunk ``fallback``, ``tracker`` or ``angles`` gives, for the part that steers in
        ``mode`` (:func:`_when`)."""
        by_fallback, by_tracker = self._steering(mode)
        return _when(xp, by_fallback, fallback, lambda: _when(xp, by_tracker, tracker, angles))

    def _scheduled(self, active: Message, consumed, t):
        """``(active, consumed)`` after the schedule's entries due at the sample ``t`` (s): the last of them
        is taken (each replaces the one before)."""
        if self.entries is None:
            return active, consumed
        xp = namespace(active.psi_ref)
        due = xp.maximum(xp.count_nonzero(self.times <= t + 1e-9), consumed)  # times non-decreasing
        last = xp.reshape(xp.maximum(due - 1, 0), (1,))
        entry = Message(*(xp.take(field, last) for field in self.entries))
        return _select(xp, due > consumed, entry, active), due

    def _start(self, observation):
        if observation.psi.shape != (1,):
            raise ValueError(
                f"the remote controller steers one boat, not {observation.psi.shape[0]} (a replay "
                "runs on the single-boat path: sailsim simulate)"
            )
        x_f, z_f = self.fallback.start(observation)
        x_t, z_t = self.tracker.start(observation)
        xp = namespace(observation.psi)
        zero, none = xp.zeros_like(observation.psi), _none(observation)
        self.split = x_f.shape[-1]
        consumed = xp.asarray(0, dtype=xp.int64)
        z = Remote(0, none.kind, none, none, consumed, z_f, z_t, Command(zero, zero), Command(zero, zero))
        return xp.concat([x_f, x_t], axis=-1), z

    def _sample(self, x, z: Remote, t, observation):
        xp = namespace(observation.psi)
        active, consumed = self._scheduled(_take(z.active, z.pending), z.consumed, t)
        fresh = (active.kind > 0) & (t - active.arrival <= self.stale_after)
        mode = xp.where(fresh, active.kind, FALLBACK)

        def target(old: _Target) -> _Target:
            return _Target(mode == HEADING, xp.where(active.kind == HEADING, active.psi_ref, old.psi_ref))

        x_f, x_t = x[:, : self.split], x[:, self.split :]
        fallback, tracker = _retarget(z.fallback, target), _retarget(z.tracker, target)
        fallback_command, tracker_command = z.fallback_command, z.tracker_command
        by_fallback, by_tracker = self._steering(mode)
        x_f, fallback, fallback_command = _when(
            xp, by_fallback,
            lambda: self.fallback.sample(z.count, x_f, fallback, fallback_command, t, observation),
            lambda: (x_f, fallback, fallback_command))
        x_t, tracker, tracker_command = _when(
            xp, by_tracker,
            lambda: self.tracker.sample(z.count, x_t, tracker, tracker_command, t, observation),
            lambda: (x_t, tracker, tracker_command))
        z = Remote(
            z.count + 1,
            mode,
            active,
            _none(observation),
            consumed,
            fallback,
            tracker,
            fallback_command,
            tracker_command,
        )
        return xp.concat([x_f, x_t], axis=-1), z

    def _columns(self, x, z: Remote, t, observation) -> dict:
        xp = namespace(observation.psi)
        columns = {"remote": xp.astype(z.mode, xp.float64)}
        columns.update(self.fallback.outputs(x[:, : self.split], z.fallback, t, observation))
        tracked = self.tracker.outputs(x[:, self.split :], z.tracker, t, observation)
        columns.update((f"remote_{name}", value) for name, value in tracked.items())
        return columns

    # the interface, sampled form (ContinuousRemoteController: with continuous states)

    def init(self, observation):
        return self._start(observation)[1]

    def step(self, state: Remote, t, observation):
        _, state = self._sample(_no_states(observation), state, t, observation)
        return state, self._steered(namespace(observation.psi), state.mode, lambda: state.fallback_command,
                                    lambda: state.tracker_command,
                                    lambda: Command(state.active.delta_s, state.active.delta_r))

    def outputs(self, state: Remote, t, observation) -> dict:
        return self._columns(_no_states(observation), state, t, observation)


class ContinuousRemoteController(RemoteController):
    """:class:`RemoteController` whose fallback or tracker has the continuous-time form: state ``(x, z)``,
    ``x`` the fallback's continuous states then the tracker's, ``z`` a :class:`Remote`."""

    def init(self, observation):
        return self._start(observation)

    def step(self, state, t, observation):
        return self._sample(*state, t, observation), None

    def flow(self, state, t, observation):
        x, z = state
        xp = namespace(x)
        x_f, x_t = x[:, : self.split], x[:, self.split :]

        def fallback():
            rate, command = self.fallback.flow(x_f, z.fallback, z.fallback_command, t, observation)
            return xp.concat([rate, xp.zeros_like(x_t)], axis=-1), command

        def tracker():
            rate, command = self.tracker.flow(x_t, z.tracker, z.tracker_command, t, observation)
            return xp.concat([xp.zeros_like(x_f), rate], axis=-1), command

        return self._steered(xp, z.mode, fallback, tracker,
                             lambda: (xp.zeros_like(x), Command(z.active.delta_s, z.active.delta_r)))

    def outputs(self, state, t, observation) -> dict:
        return self._columns(*state, t, observation)


def remote_controller(settings, mission, boat, environment) -> RemoteController:
    """The controller of a :class:`sailsim.scenario.Replay` ``settings`` (with ``mission``, None: none) for
    ``boat`` in ``environment`` (``BUILDERS["replay"]``); with no commands in ``settings``, the one that
    ``sailsim serve`` feeds."""
    from . import scenario_controller, scenario_reference

    own = settings.fallback
    if own.mode == "heading":  # the targets override its reference
        reference = overridable(scenario_reference(own, mission), settings.period)
        fallback, tracker = heading_controller(own, boat, environment, reference), None
    else:
        fallback = scenario_controller(own, mission, boat, environment)
        tracker = heading_controller(HeadingControl(), boat, environment, Inbox(settings.period))
    schedule = [
        (time, message(kind, values, arrival))
        for time, arrival, kind, values in zip(
            settings.times, settings.arrivals, settings.kinds, settings.values
        )
    ]
    continuous = is_continuous(fallback) or (tracker is not None and is_continuous(tracker))
    form = ContinuousRemoteController if continuous else RemoteController
    return form(fallback, tracker, settings.period, settings.stale_after, schedule)

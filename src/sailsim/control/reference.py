"""Heading references ``psi_r(t)`` with the derivatives the backstepping law (19)-(22) needs.

A reference (:class:`sailsim.scenario.HeadingReference`) is piecewise constant with an optional ramp:

    psi_r(t) = headings[i] + rate * max(t - ramp_start, 0),   i the last index with times[i] <= t

(``headings[0]`` also before ``times[0]``), so ``psi_r_dot = rate`` from ``ramp_start`` on (0 before)
and ``psi_r_ddot = 0``.  The steps and the ramp's start are jumps of the commands: they are the
controller's breakpoints, where the integrator stops.  Headings in rad, times in s.
"""

from __future__ import annotations

import numpy as np

from ..physics.frames import namespace

__all__ = ["heading_reference", "reference_breakpoints", "TimedReference"]


def heading_reference(reference, t):
    """``(psi_r, psi_r_dot, psi_r_ddot)`` at time ``t`` (s): rad, rad/s, rad/s^2.

    ``t`` a float or an array ``(...)``; or, for N boats at one time ``t``, the reference's fields per
    boat (batch-first): ``times`` and ``headings`` ``(N, k)``, ``rate`` and ``ramp_start`` ``(N,)``.
    """
    xp = namespace(t, reference.times, reference.headings, reference.rate, reference.ramp_start)
    t = xp.asarray(t, dtype=xp.float64)
    times = xp.asarray(reference.times, dtype=xp.float64)
    headings = xp.asarray(reference.headings, dtype=xp.float64)
    index = xp.count_nonzero(t[..., None] >= times[..., 1:], axis=-1)  # i, as times increase
    chosen = xp.arange(headings.shape[-1]) == index[..., None]
    ramping = t >= reference.ramp_start
    psi_r = (xp.sum(xp.where(chosen, headings, 0.0), axis=-1)
             + reference.rate * xp.where(ramping, t - reference.ramp_start, 0.0))
    return psi_r, xp.where(ramping, reference.rate, 0.0), xp.zeros_like(t)


def reference_breakpoints(reference, t_final: float) -> np.ndarray:
    """The instants in ``(0, t_final)`` where ``psi_r`` or ``psi_r_dot`` jumps (s)."""
    jumps = list(reference.times[1:]) + ([reference.ramp_start] if reference.rate != 0.0 else [])
    return np.array([t for t in jumps if 0.0 < t < t_final])


class TimedReference:
    """A :class:`sailsim.scenario.HeadingReference` as a reference generator: no state, no samples.

    The protocol :class:`sailsim.control.heading.HeadingController` drives (the mission guidance,
    :class:`sailsim.control.guidance.Guidance`, follows it too):

    - ``period``: sample period (s) of ``step``, None for none;
    - ``initial(t, plant, wind, current) -> state`` and ``step(state, t, plant, wind, current) -> state``
      (plant state ``(n,)``, inertial wind and current ``(3,)`` in m/s) at the instants ``k period``;
    - ``at(state, t) -> (psi_r, psi_r_dot, psi_r_ddot)`` (rad, rad/s, rad/s^2);
    - ``estimating(state)``: whether the disturbance estimate ``c_hat`` runs (else it is held at 0);
    - ``breakpoints(t_final)``: other instants where the reference jumps; ``outputs(state)``: columns.
    """

    period = None

    def __init__(self, reference):
        self.reference = reference

    def initial(self, t, plant, wind, current):
        return None

    def step(self, state, t, plant, wind, current):
        return state

    def at(self, state, t):
        return heading_reference(self.reference, t)

    def estimating(self, state) -> bool:
        return True

    def breakpoints(self, t_final: float) -> np.ndarray:
        return reference_breakpoints(self.reference, t_final)

    def outputs(self, state) -> dict[str, float]:
        return {}

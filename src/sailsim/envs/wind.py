"""The true wind of N episodes, each on its own clock, with the ``[wind]`` models of a scenario.

An episode's wind is the ``[wind]`` model's base series (constant: its speed and direction; schedule: the
scheduled points; gusty: its mean), turned by the episode's direction ``offset`` (rad), and for the
gusty model its two Ornstein-Uhlenbeck processes, gusts ``g`` and shifts ``s`` (the same law as
:func:`sailsim.environment.wind_series`: exact steps of ``grid_dt``, linear in between, ``speed(t) =
max(speed + g(t), 0)``, ``direction(t) = direction + s(t)``).  The processes are carried as their values
at the two grid points around the current control period (the environment's state stays Markov and
small) and advanced by :func:`sailsim.environment.ou_step` with counter-based standard normal draws
(:func:`sailsim.sim.sensors.standard_normal` of the episode's seed, the grid index and a channel of its
own), so that an episode's wind is the same on every engine and in any batch.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..environment import WindSeries, ou_step, wind_series
from ..params import Wind
from ..physics.frames import namespace, wind_velocity
from ..sim.sensors import CHANNELS, standard_normal

__all__ = ["GUST_CHANNEL", "SHIFT_CHANNEL", "EpisodeWind", "WindModel"]

#: Noise channels of the gusts and shifts (after the sensors' channels, so the draws are independent).
GUST_CHANNEL, SHIFT_CHANNEL = len(CHANNELS), len(CHANNELS) + 1


class EpisodeWind(NamedTuple):
    """The wind of N episodes during one control period, a function of their times ``t`` ``(N,)`` (s):
    ``base`` a :class:`WindSeries` without batch axes, ``offset`` ``(N,)`` (rad), ``start`` ``(N,)`` the
    time of the grid point before the period (s), ``grid_dt`` (s), ``gust`` and ``shift`` ``(N, 2)`` the
    processes at ``start`` and ``start + grid_dt`` (m/s, rad)."""

    base: WindSeries
    offset: object
    start: object
    grid_dt: float
    gust: object
    shift: object

    def at(self, t):
        """``(speed, direction)`` ``(N,)`` at the times ``t`` ``(N,)`` (m/s, rad, where it comes from)."""
        xp = namespace(t, self.offset)
        base = self.base if xp is np else WindSeries(*(xp.asarray(v) for v in self.base))  # traced t: JAX's
        speed, direction = base.at(t)
        w = (t - self.start) / self.grid_dt
        gust = self.gust[:, 0] + w * (self.gust[:, 1] - self.gust[:, 0])
        shift = self.shift[:, 0] + w * (self.shift[:, 1] - self.shift[:, 0])
        return xp.maximum(speed + gust, 0.0), direction + self.offset + shift

    def __call__(self, t):
        """The true wind velocity ``(N, 3)`` (inertial, m/s) at the times ``t`` ``(N,)`` (s)."""
        return wind_velocity(*self.at(t))

    def split(self):
        """``(base, numbers)``: the series, the same for every period of an environment, and this period's
        numbers (``offset, start, grid_dt, gust, shift``), which the straight-line code of one boat's loop
        takes as inputs (:mod:`sailsim.sim.straight`): the loops of all the periods share one code."""
        return self.base, tuple(self[1:])

    @classmethod
    def joined(cls, base, numbers):
        """The wind of ``base`` and ``numbers`` (:meth:`split`)."""
        return cls(base, *numbers)


class WindModel:
    """A ``[wind]`` model (:class:`sailsim.params.Wind` or a subclass) for episodes with control period
    ``period`` (s) and at most ``duration`` s long; a gusty model's ``grid_dt`` must be a multiple of the
    period."""

    def __init__(self, wind, period: float, duration: float):
        self.wind, self.period = wind, period
        self.gusty = wind.model == "gusty"
        base = Wind(speed=wind.speed, direction=wind.direction) if self.gusty else wind
        self.base = wind_series(base, duration)
        self.grid_dt = wind.grid_dt if self.gusty else period
        self.every = round(self.grid_dt / period)
        if self.every < 1 or abs(self.every * period - self.grid_dt) > 1e-9 * self.grid_dt:
            raise ValueError(f"wind.grid_dt = {self.grid_dt!r} s must be a multiple of the control period "
                             f"{period!r} s")
        if self.gusty:
            self.a_gust = math.exp(-self.grid_dt / wind.gust_time_constant)
            self.a_shift = math.exp(-self.grid_dt / wind.shift_time_constant)

    def initial(self, seed, xp):
        """The processes ``(gust, shift)``, each ``(N, 2)``, at grid points 0 and 1 for the episodes'
        seeds ``(N,)`` (zeros for a model without gusts)."""
        zero = xp.zeros(seed.shape)
        if not self.gusty:
            return xp.stack([zero, zero], axis=1), xp.stack([zero, zero], axis=1)
        w = self.wind
        out = []
        grid = (xp.zeros(seed.shape, dtype=xp.int64), xp.ones(seed.shape, dtype=xp.int64))  # points 0 and 1
        for channel, std, a in ((GUST_CHANNEL, w.gust_std, self.a_gust),
                                (SHIFT_CHANNEL, w.shift_std, self.a_shift)):
            first = std * standard_normal(seed, grid[0], channel, xp)
            second = ou_step(first, standard_normal(seed, grid[1], channel, xp), a, std)
            out.append(xp.stack([first, second], axis=1))
        return tuple(out)

    def advance(self, gust, shift, seed, k, xp):
        """The processes for the control period ``k`` ``(N,)`` from those of period ``k - 1``: moved on by
        one grid point where period ``k`` starts one (``k`` a positive multiple of ``every``)."""
        if not self.gusty:
            return gust, shift
        w = self.wind
        index = k // self.every + 1  # the grid point after period k's start
        roll = (k > 0) & (k % self.every == 0)
        out = []
        for values, channel, std, a in ((gust, GUST_CHANNEL, w.gust_std, self.a_gust),
                                        (shift, SHIFT_CHANNEL, w.shift_std, self.a_shift)):
            new = ou_step(values[:, 1], standard_normal(seed, index, channel, xp), a, std)
            out.append(xp.where(roll[:, None], xp.stack([values[:, 1], new], axis=1), values))
        return tuple(out)

    def episode_wind(self, offset, gust, shift, k, xp) -> EpisodeWind:
        """The :class:`EpisodeWind` of control period ``k`` ``(N,)``."""
        return EpisodeWind(self.base, offset, (k // self.every) * self.grid_dt, self.grid_dt, gust, shift)

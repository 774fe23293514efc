"""Wind and current that change in time, as deterministic functions ``f(t) -> (..., 3)``.

The ``[wind]`` and ``[current]`` models of a scenario (:mod:`sailsim.params`) become callables of the
time ``t`` (s) that return inertial velocities (North-West-Up, m/s, z component 0), uniform in space.
Both simulation paths use them: :func:`sailsim.sim.simulate` calls them inside the right-hand side, the
batched engine once per step.  They are pure and continuous in ``t``: random processes are drawn
once, from their seed, on a time grid and interpolated linearly, so an adaptive integrator that
evaluates the same ``t`` twice sees the same wind, and a step never meets a jump.

- :class:`WindSeries`: speed and direction sampled at ``times``, linear in between, held outside;
  it represents every wind model (:func:`wind_series`): constant (two equal samples), schedule (the
  given points) and gusty (Ornstein-Uhlenbeck processes, :func:`ornstein_uhlenbeck`);
- :class:`SinusoidalCurrent`: ``v_c(t) = velocity + amplitude sin(omega t + phase)`` (constant: amplitude 0).

Written against the array namespace of the series (NumPy or JAX), batch axes first.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .physics.frames import namespace, wind_velocity

__all__ = ["WindSeries", "SinusoidalCurrent", "ou_step", "ornstein_uhlenbeck", "wind_series", "current_model"]


class WindSeries(NamedTuple):
    """True wind sampled at ``times`` ``(K,)`` (s, increasing, K >= 2): ``speed`` ``(..., K)`` (m/s) and
    ``direction`` ``(..., K)`` (rad, where it comes from, measured like psi; not wrapped, so that it
    interpolates through a shift the short way the samples say)."""

    times: object
    speed: object
    direction: object

    def at(self, t):
        """``(speed, direction)`` at ``t`` (s): ``v[i] (1 - w) + v[i + 1] w`` between the samples ``i`` and
        ``i + 1``, ``w`` the fraction of the interval gone, the end values outside.  The same numbers for a
        float ``t`` (the interval found once, then the same operations on floats, or on the columns of a
        batch of series), on every engine and in the straight-line code, which traces it
        (:mod:`sailsim.sim.straight`); an array of times on one NumPy series (a learning environment's
        boats, a result's columns) takes ``np.interp``'s form of the same line, equal to rounding (for one
        time 7 us against the general form's 67 us, paid some 50 times an environment step).

        ``t`` a float (any series) or an array ``(M,)`` (a series without batch axes); each result has
        the series' batch shape followed by ``t``'s shape.
        """
        times, series = self.times, (self.speed, self.direction)
        if type(self.speed) is np.ndarray and isinstance(t, float):  # one time: the interval found once
            i = min(max(int(np.searchsorted(times, t, side="right")) - 1, 0), times.shape[0] - 2)
            t0, t1 = float(times[i]), float(times[i + 1])
            w = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
            if self.speed.ndim == 1:
                return tuple(float(v[i]) * (1.0 - w) + float(v[i + 1]) * w for v in series)
            return tuple(v[..., i] * (1.0 - w) + v[..., i + 1] * w for v in series)
        if type(self.speed) is np.ndarray and self.speed.ndim == 1 and type(t) is np.ndarray:
            return tuple(np.interp(t, times, v) for v in series)
        xp = namespace(t, self.speed)  # a traced t's (JAX's, the straight-line code's), else the series'
        t = xp.asarray(t, dtype=xp.float64)
        i = xp.clip(xp.searchsorted(times, t, side="right") - 1, 0, times.shape[0] - 2)
        t0, t1 = xp.take(times, i), xp.take(times, i + 1)
        w = xp.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        return tuple(xp.take(v, i, axis=-1) * (1.0 - w) + xp.take(v, i + 1, axis=-1) * w for v in series)

    def __call__(self, t):
        """True wind velocity ``v_w`` at ``t``, inertial ``(..., 3)`` (m/s), see :meth:`at`."""
        return wind_velocity(*self.at(t))


class SinusoidalCurrent(NamedTuple):
    """``v_c(t) = velocity + amplitude sin(omega t + phase)``: ``velocity``, ``amplitude`` inertial
    ``(..., 3)`` (m/s), ``omega`` (rad/s), ``phase`` (rad)."""

    velocity: object
    amplitude: object
    omega: float
    phase: float

    def __call__(self, t):
        """Current velocity at ``t`` (s, a float or an array ``(M,)``): ``(..., 3)`` or ``(M, 3)`` (m/s)."""
        xp = namespace(t, self.velocity)  # a traced t's (JAX's, the straight-line code's), else the current's
        s = xp.sin(self.omega * xp.asarray(t, dtype=xp.float64) + self.phase)
        return self.velocity + self.amplitude * s[..., None]


def ou_step(x, xi, a: float, std: float):
    """One exact step of the stationary Ornstein-Uhlenbeck process of :func:`ornstein_uhlenbeck`:
    ``x_{k+1} = a x_k + std sqrt(1 - a^2) xi_k``, ``a = exp(-dt / tau)``, ``xi_k`` standard normal
    (any array namespace)."""
    return a * x + std * math.sqrt(1.0 - a * a) * xi


def ornstein_uhlenbeck(rng: np.random.Generator, shape: tuple[int, ...], count: int, dt: float, std: float,
                       time_constant: float) -> np.ndarray:
    """``count`` samples ``x_k = x(k dt)`` of a stationary Ornstein-Uhlenbeck process, ``shape + (count,)``.

    ``dx = -x / tau dt + std sqrt(2 / tau) dW`` (mean 0, stationary standard deviation ``std``,
    correlation ``exp(-|s| / tau)``, ``tau = time_constant`` in s), sampled exactly:
    ``x_0 ~ N(0, std^2)``, ``x_{k+1} = a x_k + std sqrt(1 - a^2) xi_k`` with ``a = exp(-dt / tau)``
    and ``xi_k`` independent standard normal draws of ``rng``, drawn in time order (``xi_0`` for every
    batch index first): a longer series extends a shorter one drawn from the same generator state.
    """
    a = math.exp(-dt / time_constant)
    xi = np.moveaxis(rng.standard_normal((count,) + shape), 0, -1)
    x = np.empty_like(xi)
    x[..., 0] = std * xi[..., 0]
    for k in range(1, count):
        x[..., k] = ou_step(x[..., k - 1], xi[..., k], a, std)
    return x


def wind_series(wind, t_final: float, count: int | None = None) -> WindSeries:
    """The :class:`WindSeries` of a ``[wind]`` model (:class:`sailsim.params.Wind` or a subclass) on
    ``[0, t_final]`` (s); ``count`` boats give ``(count, K)`` samples (independent gusts per boat,
    all drawn from the one seed), else ``(K,)``.

    - constant: ``speed``, ``direction`` at 0 and 1 s (held after);
    - schedule: ``(speed, direction)`` at 0, then ``(speeds[i], directions[i])`` at ``times[i]``;
    - gusty: ``speed + g``, clipped at 0, and ``direction + s`` at ``k grid_dt`` up to past ``t_final``,
      ``g`` and ``s`` :func:`ornstein_uhlenbeck` processes drawn from two independent streams spawned
      from ``seed`` (:meth:`numpy.random.SeedSequence.spawn`): the wind up to some time does not depend
      on ``t_final``.
    """
    shape = () if count is None else (count,)
    if wind.model == "gusty":
        k = math.ceil(t_final / wind.grid_dt) + 2
        gusts, shifts = (np.random.default_rng(s) for s in np.random.SeedSequence(wind.seed).spawn(2))
        gust = ornstein_uhlenbeck(gusts, shape, k, wind.grid_dt, wind.gust_std, wind.gust_time_constant)
        shift = ornstein_uhlenbeck(shifts, shape, k, wind.grid_dt, wind.shift_std, wind.shift_time_constant)
        return WindSeries(
            wind.grid_dt * np.arange(k), np.maximum(wind.speed + gust, 0.0), wind.direction + shift
        )
    if wind.model == "schedule":
        times, speed, direction = (
            (0.0, *wind.times),
            (wind.speed, *wind.speeds),
            (wind.direction, *wind.directions),
        )
    else:
        times, speed, direction = (0.0, 1.0), (wind.speed,) * 2, (wind.direction,) * 2
    return WindSeries(
        np.array(times), *(np.broadcast_to(np.array(v), shape + (len(times),)) for v in (speed, direction))
    )


def horizontal_vector(north_west):
    """An inertial vector ``(..., 3)`` from its horizontal components ``[north, west]`` ``(..., 2)``."""
    north_west = np.asarray(north_west, dtype=float)
    return np.concatenate([north_west, np.zeros(north_west.shape[:-1] + (1,))], axis=-1)


def current_model(current) -> SinusoidalCurrent:
    """The :class:`SinusoidalCurrent` of a ``[current]`` model (:class:`sailsim.params.Current` or
    :class:`sailsim.params.TidalCurrent`); a constant current has amplitude 0."""
    amplitude = getattr(current, "amplitude", (0.0, 0.0))
    omega = 2.0 * math.pi / current.period if current.model == "tidal" else 0.0
    return SinusoidalCurrent(horizontal_vector(current.velocity), horizontal_vector(amplitude), omega,
                        getattr(current, "phase", 0.0))

"""What the boat measures: the observation of the plant state (:func:`observe`) and the ``[sensors]`` model
of seeded noise and bias (:func:`measure`), batch-first and written against the array namespace.

The noise is counter-based: the standard normal draw of update ``k`` (the k-th sample at the sensors'
``rate``), channel ``c`` and seed ``s`` is a pure function of ``(s, k, c)`` (SplitMix64 hashes of the
three, Steele, Lea and Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014, turned into
a normal by the Box-Muller transform), so the same seed gives the same noise on every engine, for one
boat or in any batch, without storing a sequence.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.interface import Observation
from ..physics.frames import (
    Vector,
    direction_from,
    horizontal_norm,
    namespace,
    to_body,
    to_inertial,
    vector,
    wrap_angle,
)
from ..physics.memo import by_identity

__all__ = ["CHANNELS", "observe", "standard_normal", "measure"]

#: The noise channels, in the order of their counters.
CHANNELS = ("heading", "yaw_rate", "north", "west", "speed", "wind_angle", "wind_speed")

_GOLDEN, _M1, _M2 = 0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB


def observe(model, plant, t, wind, current) -> Observation:
    """The exact :class:`~sailsim.control.interface.Observation` of plant states ``(N, n)`` at ``t`` (s) in
    the inertial ``wind`` and ``current`` (``(3,)`` or ``(N, 3)``, m/s)."""
    xp = namespace(plant)
    names = model.state_names
    kin = model.kinematics(plant)
    ground = to_inertial(kin.R, kin.v)
    psi = plant[:, 2]
    zero = xp.zeros_like(psi)
    wind = vector(wind)
    apparent = to_body(kin.R, wind) - kin.v  # the masthead's apparent wind, body frame, at G
    tws, twd = _true_wind(wind)
    return Observation(
        t=zero + t, x=plant[:, 0], y=plant[:, 1], psi=psi,
        phi=plant[:, names.index("phi")] if "phi" in names else zero,
        theta=plant[:, names.index("theta")] if "theta" in names else zero,
        u=plant[:, 3], v=plant[:, 4], r=plant[:, 5],
        stw=horizontal_norm(ground - vector(current)),
        sog=horizontal_norm(ground), cog=xp.atan2(ground.y, ground.x),
        aws=horizontal_norm(apparent), awa=xp.atan2(-apparent.y, -apparent.x),
        tws=zero + tws, twd=zero + twd)


@by_identity(maxsize=8)
def _true_wind(wind: Vector):
    """``(tws, twd)`` of the inertial ``wind``: once for a wind constant in time (the engines pass the same
    one again)."""
    return horizontal_norm(wind), direction_from(wind)


def _mix(xp, z):
    """SplitMix64's finaliser of ``z`` (uint64 arrays, wrapping arithmetic)."""
    z = z + xp.asarray(_GOLDEN, dtype=xp.uint64)
    z = (z ^ (z >> xp.asarray(30, dtype=xp.uint64))) * xp.asarray(_M1, dtype=xp.uint64)
    z = (z ^ (z >> xp.asarray(27, dtype=xp.uint64))) * xp.asarray(_M2, dtype=xp.uint64)
    return z ^ (z >> xp.asarray(31, dtype=xp.uint64))


def standard_normal(seed, k, channel: int, xp=np):
    """The standard normal draw for ``seed`` (``(N,)`` or an int), update ``k`` and ``channel`` (ints)."""
    with np.errstate(over="ignore"):
        h = _mix(xp, _mix(xp, xp.asarray(seed, dtype=xp.uint64)) ^ xp.asarray(k, dtype=xp.uint64))
        words = [_mix(xp, h ^ xp.asarray(2 * channel + i, dtype=xp.uint64)) >> xp.asarray(11, dtype=xp.uint64)
                 for i in (0, 1)]
    u1 = (xp.astype(words[0], xp.float64) + 1.0) * 2.0**-53  # (0, 1]
    u2 = xp.astype(words[1], xp.float64) * 2.0**-53  # [0, 1)
    return xp.sqrt(-2.0 * xp.log(u1)) * xp.cos(2.0 * math.pi * u2)


def measure(sensors, observation: Observation, k) -> Observation:
    """``observation`` as the ``[sensors]`` (:class:`sailsim.scenario.Sensors`) read it at update ``k``.

    Each channel reads ``true + bias + std * n`` with ``n`` the draw of :func:`standard_normal`: heading
    ``psi``, yaw rate ``r``, position ``x`` and ``y`` (``position_std`` each), speed through the water
    ``stw``; the wind instrument's angle error shifts both ``awa`` and ``twd`` and its speed error both
    ``aws`` and ``tws`` (true wind is derived from the vane and the cups).  Speeds are floored at 0;
    ``u, v, phi, theta, sog, cog`` pass unchanged.
    """
    xp = namespace(observation.psi)
    s = sensors

    def noisy(channel: str, value, bias, std):
        return value + bias + std * standard_normal(s.seed, k, CHANNELS.index(channel), xp)

    angle_error = noisy("wind_angle", 0.0, s.wind_angle_bias, s.wind_angle_std)
    speed_error = noisy("wind_speed", 0.0, s.wind_speed_bias, s.wind_speed_std)
    o = observation
    return o._replace(
        psi=noisy("heading", o.psi, s.heading_bias, s.heading_std),
        r=noisy("yaw_rate", o.r, s.yaw_rate_bias, s.yaw_rate_std),
        x=noisy("north", o.x, 0.0, s.position_std), y=noisy("west", o.y, 0.0, s.position_std),
        stw=xp.maximum(noisy("speed", o.stw, s.speed_bias, s.speed_std), 0.0),
        awa=wrap_angle(o.awa + angle_error), twd=o.twd + angle_error,
        aws=xp.maximum(o.aws + speed_error, 0.0), tws=xp.maximum(o.tws + speed_error, 0.0))

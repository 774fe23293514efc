"""Sail and rudder actuators: commands to angles, batch-first."""

from __future__ import annotations

from ..physics.frames import namespace

__all__ = ["saturate", "servo_rate"]


def saturate(command, limit):
    """The command clipped to the travel ``[-limit, limit]`` (rad)."""
    xp = namespace(command)
    return xp.clip(xp.asarray(command), -limit, limit)


def servo_rate(angle, command, time_constant, rate_max):
    """Servo angle rate, rad/s: a first-order lag ``(command - angle) / time_constant`` clipped to
    ``+-rate_max`` (``rate_max = inf`` for a pure lag).  The rate is the ``delta_dot`` of eqs. (1), (3)."""
    xp = namespace(angle, command)
    return xp.clip((command - angle) / time_constant, -rate_max, rate_max)

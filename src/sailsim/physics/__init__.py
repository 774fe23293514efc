"""Pure force and torque kernels, batch-first (section 3.1 of the paper).

:func:`component_loads` gathers the loads that every model shares (sail, rudder, keel, hull
resistance and rotational damping); hydrostatic restoring and the inertial terms are in
:mod:`sailsim.physics.hull` because each model keeps a different part of them.
"""

from __future__ import annotations

from typing import NamedTuple

from .foils import FoilLoad, keel_load, rudder_load, sail_load
from .frames import dot, vector
from .hull import resistance, rotational_damping

__all__ = ["Loads", "component_loads"]


class Loads(NamedTuple):
    """Body-frame loads on the boat (N, N m) and the foils' apparent velocities (m/s)."""

    sail: FoilLoad
    rudder: FoilLoad
    keel: FoilLoad
    hull_force: object
    hull_torque: object

    @property
    def force(self):
        """Sum of the component forces ``F_s + F_r + F_k + F_d`` (N, body frame)."""
        return self.sail.force + self.rudder.force + self.keel.force + self.hull_force

    @property
    def torque(self):
        """Sum of the component torques about G ``tau_s + tau_r + tau_k + tau_d`` (N m, body frame)."""
        return self.sail.torque + self.rudder.torque + self.keel.torque + self.hull_torque

    def torque_about(self, axis):
        """The sum of the torques' components along the body ``axis`` (a unit Vector), N m: ``axis . torque``
        without the other components (the 3-DOF model's yaw moment of (18))."""
        return (self.sail.torque_about(axis) + self.rudder.torque_about(axis) + self.keel.torque_about(axis)
                + dot(axis, self.hull_torque))


def component_loads(boat, environment, v, omega, wind_body, current_body,
                    delta_s, delta_r, delta_s_dot=0.0, delta_r_dot=0.0, exact: bool = True) -> Loads:
    """All aero- and hydrodynamic loads of section 3.1 for body velocity ``v`` and rate ``omega``.

    Vectors (:class:`~sailsim.physics.frames.Vector` s or ``(..., 3)`` arrays) in the body frame:
    ``wind_body`` and ``current_body`` are the true wind and current in body coordinates (m/s);
    ``delta_*`` in rad, ``delta_*_dot`` in rad/s (zero for held inputs).
    """
    hull = boat.hull
    v, omega, wind_body, current_body = (vector(a) for a in (v, omega, wind_body, current_body))
    relative = v - current_body
    return Loads(
        sail=sail_load(boat.sail, environment.rho_air, v, omega, wind_body, delta_s, delta_s_dot, exact),
        rudder=rudder_load(
            boat.rudder, environment.rho_water, v, omega, current_body, delta_r, delta_r_dot, exact
        ),
        keel=keel_load(boat.keel, environment.rho_water, v, omega, current_body, exact),
        hull_force=resistance(relative, hull.resistance_quadratic, hull.resistance_linear),
        hull_torque=rotational_damping(omega, hull.rotational_quadratic, hull.rotational_linear),
    )

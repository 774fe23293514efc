"""Force kernels against analytic facts: lift/drag decomposition, zero flow, normality, signs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sailsim.physics import component_loads
from sailsim.physics.foils import (
    angle_of_attack,
    foil_force,
    keel_load,
    lift_drag_coefficients,
    rudder_load,
    sail_load,
)
from sailsim.physics.frames import (
    cross,
    dot,
    euler_zyx,
    foil_axes,
    matmul,
    matrix,
    rot_x,
    rot_y,
    rot_z,
    skew,
    to_body,
    to_inertial,
    vector,
    wind_velocity,
    wrap_angle,
)
from sailsim.physics.hull import munk_moment, resistance, restoring, rotational_damping


def test_lift_coefficient_peaks_at_45_degrees_with_value_c1():
    alpha = np.linspace(-math.pi / 2, math.pi / 2, 18001)
    _, lift = lift_drag_coefficients(alpha, 0.05, 1.3)
    assert abs(alpha[np.argmax(lift)] - math.pi / 4) < 1e-3
    assert np.max(lift) == pytest.approx(1.3)


def test_exact_force_splits_into_drag_along_and_lift_across_the_flow(rng):
    """Eq. (1): the component along v_a is -lam C_D |v_a|^2, the one across it lam C_L |v_a|^2 (model 11)."""
    va = rng.normal(size=(200, 3))
    delta = rng.uniform(-math.pi, math.pi, 200)
    _, normal = foil_axes(delta)
    lam, c0, c1 = 0.36, 0.05, 1.1
    force = foil_force(lam, c0, c1, va, normal, exact=True).array()
    speed = np.linalg.norm(va, axis=-1)
    alpha = angle_of_attack(va, normal)
    drag_coef, lift_coef = lift_drag_coefficients(alpha, c0, c1)
    along = np.sum(force * va, axis=-1) / speed
    assert np.allclose(along, -lam * drag_coef * speed**2, rtol=1e-12, atol=1e-12)
    across = np.linalg.norm(force - along[:, None] * va / speed[:, None], axis=-1)
    assert np.allclose(across, lam * np.abs(lift_coef) * speed**2, rtol=1e-10, atol=1e-12)


def test_simplified_force_is_normal_to_the_foil(rng):
    va = rng.normal(size=(100, 3))
    i_f, j_f = foil_axes(rng.uniform(-3, 3, 100))
    force = foil_force(0.5, 0.05, 1.0, va, j_f, exact=False)
    assert np.allclose(dot(force, i_f), 0.0, atol=1e-12)
    assert np.allclose(force.z, 0.0, atol=1e-12)


def test_exact_force_is_normal_when_c0_is_zero(rng):
    va = rng.normal(size=(100, 3))
    i_f, j_f = foil_axes(rng.uniform(-3, 3, 100))
    assert np.allclose(dot(foil_force(0.5, 0.0, 1.0, va, j_f), i_f), 0.0, atol=1e-12)


def test_foil_force_never_does_positive_work_on_the_flow(rng):
    va = rng.normal(size=(500, 3))
    _, j_f = foil_axes(rng.uniform(-3, 3, 500))
    assert np.all(dot(foil_force(0.5, 0.02, 1.0, va, j_f), vector(va)) <= 1e-15)


def test_zero_relative_flow_gives_zero_loads(boat, env):
    zero = np.zeros(3)
    loads = component_loads(boat, env, zero, zero, zero, zero, 0.3, -0.2)
    assert np.allclose(loads.force, 0.0) and np.allclose(loads.torque, 0.0)
    # moving with the current and the wind: no hydrodynamic and no aerodynamic load either
    drift = np.array([0.4, -0.3, 0.0])
    loads = component_loads(boat, env, drift, zero, drift, drift, 0.3, -0.2)
    assert np.allclose(loads.force, 0.0) and np.allclose(loads.torque, 0.0)


def test_rudder_turns_a_boat_moving_ahead_to_starboard(boat, env):
    """Positive delta_r: clockwise yaw torque, tau_r3 ~ -lam_r c1 r_r |v|^2 sin(2 delta_r) (section 4.1)."""
    v = np.array([1.5, 0.0, 0.0])
    for delta_r in (0.05, 0.2, 0.5):
        load = rudder_load(boat.rudder, env.rho_water, v, np.zeros(3), np.zeros(3), delta_r, 0.0, exact=False)
        expected = (
            -0.5
            * env.rho_water
            * boat.rudder.area
            * boat.rudder.c1
            * boat.rudder.r
            * 1.5**2
            * math.sin(2 * delta_r)
        )
        assert load.torque[2] < 0
        # the paper's approximation neglects l_r << r_r: agree within l_r / r_r
        assert load.torque[2] == pytest.approx(expected, rel=2 * boat.rudder.l / boat.rudder.r)


def test_sail_pushes_forward_and_to_leeward_on_a_beam_reach(boat, env):
    """Wind from port (from West for a boat heading North), boom eased to starboard: positive drive."""
    wind_body = np.asarray(wind_velocity(5.0, math.pi / 2))  # psi = 0: body = inertial
    load = sail_load(boat.sail, env.rho_air, np.zeros(3), np.zeros(3), wind_body, 0.7, 0.0)
    assert load.force[0] > 0  # drive
    assert load.force[1] < 0  # pushed to starboard, away from the wind
    assert load.torque[0] > 0  # heels to starboard (positive roll: port side up)


def test_apparent_velocity_includes_rotation_and_sheet_rate(boat, env):
    omega = np.array([0.0, 0.0, 0.5])
    load = sail_load(boat.sail, env.rho_air, np.zeros(3), omega, np.zeros(3), 0.0, 0.0)
    lever = np.array([boat.sail.r - boat.sail.l, 0.0, boat.sail.h])
    assert np.allclose(load.apparent_velocity, np.cross(omega, lever))
    moving = sail_load(boat.sail, env.rho_air, np.zeros(3), np.zeros(3), np.zeros(3), 0.0, 2.0)
    assert np.allclose(moving.apparent_velocity, [0.0, -boat.sail.l * 2.0, 0.0])
    rudder = rudder_load(boat.rudder, env.rho_water, np.zeros(3), np.zeros(3), np.zeros(3), 0.0, 1.0)
    assert np.allclose(rudder.apparent_velocity, [0.0, -boat.rudder.l, 0.0])


def test_keel_lift_opposes_leeway(boat, env):
    load = keel_load(boat.keel, env.rho_water, np.array([1.0, 0.1, 0.0]), np.zeros(3), np.zeros(3))
    assert load.force[1] < 0 and load.force[0] < 0


def test_resistance_opposes_motion_in_both_directions(rng):
    for v in rng.normal(size=(50, 3)):
        f = resistance(v, (1.7, 37.0, 0.5), (0.2, 2.0, 0.1)).array()
        assert np.all(f * v <= 0) and np.allclose(resistance(-v, (1.7, 37.0, 0.5), (0.2, 2.0, 0.1)), -f)
        t = rotational_damping(v, (0.4, 0.1, 2.6), (1.6, 0.1, 0.3)).array()
        assert np.all(t * v <= 0)


def test_restoring_rights_the_boat_and_floats_it_level():
    R = euler_zyx(0.2, -0.1, 1.0)
    force, torque = restoring(R, 150.0, 150.0, 0.2, 2.0, 0.2, -0.1)
    assert np.allclose(force, 0.0)
    assert torque[0] < 0 and torque[1] > 0 and torque[2] == 0
    force, _ = restoring(matrix(np.eye(3)), 150.0, 160.0, 0.2, 2.0, 0.0, 0.0)
    assert np.allclose(force, [0, 0, 10.0])


def test_munk_moment_yaw_part():
    assert munk_moment(np.array([1.8, 11.1, 40.0]), np.array([1.2, 0.3, 0.0]))[2] == pytest.approx(
        -(11.1 - 1.8) * 1.2 * 0.3
    )


def test_rotations_are_orthonormal_and_compose(rng):
    angles = rng.uniform(-3, 3, size=(20, 3))
    for R in (rot_x(angles[:, 0]), rot_y(angles[:, 1]), rot_z(angles[:, 2]), euler_zyx(*angles.T)):
        R = R.array()
        assert np.allclose(R @ R.mT, np.eye(3)) and np.allclose(np.linalg.det(R), 1.0)
    R = euler_zyx(*angles.T)
    composed = (rot_z(angles[:, 2]).array() @ rot_y(angles[:, 1]).array() @ rot_x(angles[:, 0]).array())
    assert np.allclose(R.array(), composed) and np.allclose(matmul(R, R).array(), R.array() @ R.array())
    vectors = rng.normal(size=(20, 3))
    assert np.allclose(to_body(R, to_inertial(R, vectors)).array(), vectors)
    assert np.allclose(to_inertial(R, vectors).array(), (R.array() @ vectors[:, :, None])[..., 0])
    a, b = vector(vectors), vector(vectors[::-1])
    assert np.allclose(to_inertial(skew(a), b).array(), np.cross(vectors, vectors[::-1]))
    assert np.allclose(cross(a, b).array(), np.cross(vectors, vectors[::-1]))


def test_wrap_angle_is_idempotent_and_preserves_the_angle(rng):
    a = rng.uniform(-50, 50, 1000)
    w = wrap_angle(a)
    assert np.all((w >= -math.pi) & (w < math.pi))
    assert (
        np.allclose(wrap_angle(w), w)
        and np.allclose(np.sin(w), np.sin(a))
        and np.allclose(np.cos(w), np.cos(a))
    )


def test_wind_from_north_blows_south():
    assert np.allclose(wind_velocity(5.0, 0.0), [-5.0, 0.0, 0.0])
    assert np.allclose(wind_velocity(2.0, math.pi / 2), [0.0, -2.0, 0.0])


def test_kernels_broadcast_over_a_batch(boat, env, rng):
    v = rng.normal(size=(7, 3))
    omega = rng.normal(size=(7, 3))
    wind = rng.normal(size=(7, 3))
    deltas = rng.uniform(-1, 1, size=(7, 2))
    batch = component_loads(boat, env, v, omega, wind, 0 * wind, deltas[:, 0], deltas[:, 1])
    for k in range(7):
        single = component_loads(boat, env, v[k], omega[k], wind[k], 0 * wind[k], deltas[k, 0], deltas[k, 1])
        assert np.allclose(batch.force.array()[k], single.force)
        assert np.allclose(batch.torque.array()[k], single.torque)


def test_a_foil_angle_changed_in_place_gives_the_new_loads(boat, env):
    """The foils' geometry is cached by identity for the engines' read-only held angles: an array of the
    caller's, changed in place between two calls, is read again."""
    delta = np.array([0.3, 0.5])
    v, wind = np.array([1.0, 0.0, 0.0]), np.array([-3.0, 1.0, 0.0])
    first = sail_load(boat.sail, env.rho_air, v, np.zeros(3), wind, delta, 0.0).force.array()
    delta[:] = [0.1, 0.2]
    again = sail_load(boat.sail, env.rho_air, v, np.zeros(3), wind, delta, 0.0).force.array()
    fresh = sail_load(boat.sail, env.rho_air, v, np.zeros(3), wind, np.array([0.1, 0.2]), 0.0).force.array()
    assert not np.allclose(first, again) and np.array_equal(again, fresh)

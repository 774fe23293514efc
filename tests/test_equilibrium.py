"""Steady states of the 3-DOF model and the polar from them: residual, head to wind, mirror symmetry,
best sail angle, and a simulation started at the equilibrium that stays there."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sailsim.analysis.equilibrium import residual, solve_equilibrium, steady_polar
from sailsim.params import Environment
from sailsim.physics.frames import wind_velocity, wrap_angle
from sailsim.presets import DEFAULT_BOAT
from sailsim.sim.batch import simulate_batch

TWS = np.array([3.0, 8.0])
TWA = np.radians(np.arange(-180.0, 181.0, 15.0))


@pytest.fixture(scope="module")
def polar():
    return steady_polar(DEFAULT_BOAT, TWS, TWA)


def test_the_residual_vanishes_at_the_solutions(polar):
    ok = polar.converged
    unknowns = np.stack([polar.u, polar.v, polar.delta_r], axis=-1)[ok]
    f = residual(unknowns, DEFAULT_BOAT, Environment(), polar.tws[ok], polar.twa[ok], polar.delta_s[ok])
    assert np.abs(f).max() < 1e-9
    assert ok[:, np.abs(TWA) >= math.radians(45)].all()
    assert (np.abs(polar.delta_r[ok]) <= DEFAULT_BOAT.limits.delta_r_max).all()
    assert polar.speed.shape == polar.delta_s.shape == (2, TWA.size)


def test_head_to_wind_has_no_forward_equilibrium(polar):
    """With the wind from ahead every sail angle drives the boat astern: every solution found (some with
    the rudder past its limit) has u < 0; the polar's speed is 0, not sailable."""
    sails = np.radians(np.linspace(-90.0, 90.0, 37))
    eq = solve_equilibrium(DEFAULT_BOAT, 5.0, 0.0, sails)
    assert (eq.residual < 1e-9).all() and (eq.u < 0).all() and eq.converged.sum() > 20
    head = np.abs(TWA) < 1e-12
    assert (polar.speed[:, head] == 0).all() and not polar.sailable[:, head].any()
    assert (polar.u[:, head] < 0).all()


def test_polar_is_mirror_symmetric(polar):
    """twa -> -twa gives the same speed and u, with v, leeway, delta_s, delta_r mirrored."""
    flip = slice(None, None, -1)
    np.testing.assert_allclose(polar.speed, polar.speed[:, flip], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(polar.u, polar.u[:, flip], rtol=1e-9, atol=1e-12)
    inner = slice(1, -1)  # +-180 degrees: the same wind, both tacks allowed
    for name in ("v", "leeway", "delta_s", "delta_r"):  # wrapped: astern, the leeway is pi or -pi
        value = getattr(polar, name)[:, inner]
        np.testing.assert_allclose(wrap_angle(value + value[:, flip]), 0.0, atol=1e-9, err_msg=name)
    assert (np.sign(polar.delta_s[polar.sailable]) == np.sign(polar.twa[polar.sailable])).all()


def test_the_chosen_sail_angle_beats_its_neighbours(polar):
    ok = polar.sailable
    for offset in (-1.0, 1.0):
        sail = np.clip(np.abs(polar.delta_s[ok]) + math.radians(offset), 0.0, DEFAULT_BOAT.limits.delta_s_max)
        eq = solve_equilibrium(DEFAULT_BOAT, polar.tws[ok], polar.twa[ok], np.sign(polar.twa[ok]) * sail,
                               guess=np.stack([polar.u[ok], polar.v[ok], polar.delta_r[ok]], axis=-1))
        assert (~eq.converged | (eq.u <= polar.u[ok] + 1e-9)).all()
    # and it is a real optimum: the speed varies with the sail angle by more than that
    assert np.ptp(solve_equilibrium(DEFAULT_BOAT, 8.0, math.pi / 2, np.radians([10, 40, 80])).u) > 0.5


def test_an_open_loop_run_started_at_the_equilibrium_stays_there(polar):
    """Batched 3-DOF runs of 200 s from the equilibria (reaches and runs, where it is stable open loop:
    close-hauled in a fresh wind it is not, weather helm grows) keep u, v, r and psi to 1e-8.  (Measured:
    within 1.6e-9; the two close-hauled cases left out are 2e-5 off by 200 s, 0.13 by 300 s.)"""
    keep = polar.sailable & (np.abs(polar.twa) >= math.radians(45))
    count = int(keep.sum())
    state0 = np.zeros((count, 6))
    state0[:, 3], state0[:, 4] = polar.u[keep], polar.v[keep]
    run = simulate_batch("3dof", DEFAULT_BOAT, state0, t_final=200.0, dt=0.1,
                         wind=wind_velocity(polar.tws[keep], polar.twa[keep]), delta_s=polar.delta_s[keep],
                         delta_r=polar.delta_r[keep], mean_window=30.0, mean_columns=("leeway",))
    assert run.success.all() and count > 30
    np.testing.assert_allclose(run.final[:, 2:], state0[:, 2:], rtol=0, atol=1e-8)
    np.testing.assert_allclose(run.means["leeway"], polar.leeway[keep], rtol=0, atol=1e-8)

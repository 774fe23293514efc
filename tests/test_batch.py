"""The batched fixed-step engine: agreement with the scipy single-boat path, convergence order,
per-boat parameters, zero-order-hold control, failures that stay local, summaries."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sailsim.control import Command
from sailsim.models import Inputs, get_model
from sailsim.params import Current, Environment, Wind
from sailsim.physics.frames import wind_velocity
from sailsim.presets import DEFAULT_BOAT
from sailsim.scenario import Actuators, OpenLoop, Scenario, Solver
from sailsim.sim import simulate
from sailsim.sim.batch import broadcast_boat, simulate_batch, stack_boats

WIND = wind_velocity(5.0, 1.2)  # 5 m/s from 69 degrees: a reach on port tack at psi = 0


def scaled(boat, factor):
    """``boat`` with every number of its sail, rudder, keel and hull scaled by ``factor``."""
    def scale(part):
        changes = {}
        for f in dataclasses.fields(part):
            value = getattr(part, f.name)
            if isinstance(value, float):
                changes[f.name] = value * factor
            elif isinstance(value, tuple):
                changes[f.name] = tuple(factor * x for x in value)
        return dataclasses.replace(part, **changes)
    return dataclasses.replace(boat, sail=scale(boat.sail), rudder=scale(boat.rudder), keel=scale(boat.keel),
                               hull=scale(boat.hull), six_dof=scale(boat.six_dof))


@pytest.mark.parametrize("model", ["3dof", "4dof", "6dof"])
def test_rhs_with_per_boat_parameters_wind_current_and_inputs_equals_each_boat_alone(model):
    """Every kernel broadcasts (N,) parameters: N = 3 catches a silent (N, 3) - (N,) misalignment."""
    rng = np.random.default_rng(3)
    boats = [scaled(DEFAULT_BOAT, f) for f in (0.8, 1.0, 1.3)]
    envs = [
        Environment(rho_air=1.2 + 0.01 * k, rho_water=1000.0 + 10 * k, g=9.8 + 0.01 * k) for k in range(3)
    ]
    env = Environment(
        *(np.array([getattr(e, f.name) for e in envs]) for f in dataclasses.fields(Environment))
    )
    m = get_model(model)
    state = 0.3 * rng.normal(size=(3, len(m.state_names)))
    wind, current = rng.normal(size=(3, 3)), 0.1 * rng.normal(size=(3, 3))
    ds, dr, ds_dot, dr_dot = rng.normal(size=(4, 3))
    batched = m.rhs(state, Inputs(ds, dr, ds_dot, dr_dot), stack_boats(boats), env, wind, current)
    alone = [
        m.rhs(state[k], Inputs(ds[k], dr[k], ds_dot[k], dr_dot[k]), boats[k], envs[k], wind[k], current[k])
        for k in range(3)
    ]
    np.testing.assert_allclose(batched, np.stack(alone), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("model, servo", [("3dof", False), ("4dof", True), ("6dof", False)])
def test_batched_run_agrees_with_the_scipy_single_boat_path(model, servo):
    """Same open-loop scenario (with current; a servo lagging towards its command, not rate-limited: the
    kink of the clip would cost RK4 its order): RK4 at dt = 0.02 s against DOP853 at rtol 1e-11 agrees
    to 1e-6 relative on the final state and at every output row (scales floored at 0.1 m/s, rad)."""
    scenario = Scenario(boat=DEFAULT_BOAT, model=model, t_final=20.0, output_dt=1.0, wind=Wind(5.0, 1.2),
                        current=Current((0.1, -0.2)), initial={"u": 0.5, "psi": 0.3, "delta_s": 0.6},
                        control=OpenLoop(delta_s=0.7, delta_r=0.05),
                        actuators=Actuators(kind="servo" if servo else "ideal"),
                        solver=Solver("DOP853", 0.1, 1e-11, 1e-12))
    reference = simulate(scenario)
    names = get_model(model).state_names
    state0 = [
        [scenario.initial.get(name, 0.0) for name in names] + ([0.6, 0.0] if servo else [])
    ]  # delta_r centred
    batch = simulate_batch(
        model,
        DEFAULT_BOAT,
        state0,
        t_final=20.0,
        dt=0.02,
        wind=WIND,
        current=(0.1, -0.2, 0.0),
        delta_s=0.7,
        delta_r=0.05,
        actuators=scenario.actuators,
        record_every=50,
    )
    trajectory = batch.trajectory(0)
    assert trajectory.success and len(trajectory) == len(reference) == 21
    final = np.array([reference[name][-1] for name in names])
    np.testing.assert_allclose(batch.final[0], final, rtol=0, atol=1e-6 * np.abs(final).max())
    for name in (*names, "delta_s", "delta_r", "speed", "leeway"):
        scale = np.abs(reference[name]).max() + 0.1
        np.testing.assert_allclose(trajectory[name], reference[name], rtol=0, atol=1e-6 * scale, err_msg=name)


@pytest.mark.parametrize("method, h, order", [("rk4", 0.05, 4), ("rk2", 0.05, 2), ("euler", 0.02, 1)])
def test_fixed_step_schemes_show_their_order(method, h, order):
    """Smooth case (linear hull damping only: no |v| v kink): halving dt divides the error by 2^order,
    estimated from three runs ``|y(h) - y(h/2)| / |y(h/2) - y(h/4)|``."""
    hull = dataclasses.replace(DEFAULT_BOAT.hull, resistance_quadratic=(0.0, 0.0, 0.0),
                               rotational_quadratic=(0.0, 0.0, 0.0))
    boat = dataclasses.replace(DEFAULT_BOAT, hull=hull)
    finals = [
        simulate_batch(
            "3dof",
            boat,
            [[0, 0, 0, 1.0, 0.1, 0.05]],
            t_final=8.0,
            dt=h / 2**k,
            method=method,
            wind=WIND,
            delta_s=0.7,
            delta_r=0.1,
        ).final[0]
        for k in range(3)
    ]
    ratio = np.abs(finals[0] - finals[1]).max() / np.abs(finals[1] - finals[2]).max()
    assert ratio == pytest.approx(2.0**order, rel=0.12)


def test_per_boat_parameters_give_each_boat_its_own_result_whatever_the_batch():
    """Boats with their own parameters, wind, current, state and angles: each result equals the boat run
    alone (N = 1), and batches of 1, 2 and 5 agree boat by boat."""
    rng = np.random.default_rng(7)
    boats = [scaled(DEFAULT_BOAT, f) for f in (0.7, 0.9, 1.0, 1.2, 1.5)]
    state0 = np.zeros((5, 6))
    state0[:, 3] = rng.uniform(0.0, 1.0, 5)
    wind = wind_velocity(rng.uniform(3.0, 8.0, 5), rng.uniform(-2.5, 2.5, 5))
    current = np.c_[rng.uniform(-0.2, 0.2, (5, 2)), np.zeros(5)]
    delta_s, delta_r = rng.uniform(-0.8, 0.8, 5), rng.uniform(-0.1, 0.1, 5)

    def run(index):
        index = list(index)
        return simulate_batch(
            "3dof",
            stack_boats([boats[k] for k in index]),
            state0[index],
            t_final=10.0,
            dt=0.05,
            wind=wind[index],
            current=current[index],
            delta_s=delta_s[index],
            delta_r=delta_r[index],
        ).final

    everything = run(range(5))
    for k in range(5):
        np.testing.assert_allclose(run([k])[0], everything[k], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(run([3, 1]), everything[[3, 1]], rtol=1e-12, atol=1e-12)
    assert np.ptp(everything[:, 3]) > 0.1  # the boats really differ


def test_broadcast_boat_equals_stacking_the_changed_boats():
    areas, linear = [0.4, 0.59, 0.8], [[0.2, 2.0, 0.0], [0.5, 3.0, 0.0], [1.0, 1.0, 0.0]]
    boats = [dataclasses.replace(DEFAULT_BOAT, sail=dataclasses.replace(DEFAULT_BOAT.sail, area=a),
                                 hull=dataclasses.replace(DEFAULT_BOAT.hull, resistance_linear=tuple(c)))
             for a, c in zip(areas, linear)]
    broadcast = broadcast_boat(DEFAULT_BOAT, {"sail.area": areas, "hull.resistance_linear": linear})
    state0 = np.tile([0, 0, 0, 0.5, 0, 0], (3, 1))
    runs = [simulate_batch("3dof", b, state0, t_final=5.0, wind=WIND, delta_s=0.7).final
            for b in (broadcast, stack_boats(boats))]
    np.testing.assert_allclose(runs[0], runs[1], rtol=1e-13, atol=1e-13)
    with pytest.raises(KeyError, match="sail.aera"):
        broadcast_boat(DEFAULT_BOAT, {"sail.aera": areas})
    with pytest.raises(ValueError, match="lengths"):
        broadcast_boat(DEFAULT_BOAT, {"sail.area": areas, "hull.m": [15.0, 16.0]})


def test_a_failing_boat_is_frozen_and_flagged_while_the_others_go_on():
    state0 = np.tile([0, 0, 0, 0.5, 0, 0], (3, 1))
    state0[1, 3] = 1e200  # its forces overflow to inf on the first step
    batch = simulate_batch("3dof", DEFAULT_BOAT, state0, t_final=5.0, dt=0.05, wind=WIND, delta_s=0.7,
                           mean_window=1.0, mean_columns=("u",))
    alone = simulate_batch("3dof", DEFAULT_BOAT, state0[[0]], t_final=5.0, dt=0.05, wind=WIND, delta_s=0.7)
    assert batch.success.tolist() == [True, False, True]
    assert batch.t_failed[1] == pytest.approx(0.05) and np.isnan(batch.t_failed[[0, 2]]).all()
    np.testing.assert_array_equal(batch.final[1], state0[1])
    np.testing.assert_allclose(batch.final[[0, 2]], np.repeat(alone.final, 2, axis=0), rtol=1e-12)
    assert np.isnan(batch.means["u"][1]) and np.isfinite(batch.means["u"][[0, 2]]).all()


class _Jump:
    """Commands a rudder jump at t = 4 s; its step times are recorded (a test spy, outside the state)."""

    period = 0.5

    def __init__(self):
        self.calls = []

    def init(self, observation):
        return None

    def step(self, state, t, observation):
        self.calls.append(t)
        return state, Command(0.7, np.where(t >= 4.0, 1.0, 0.0) + 0.0 * observation.psi)


def test_sampled_controller_is_held_between_samples():
    """A command that jumps at t = 4 s, sampled every 0.5 s, equals two open-loop runs joined at 4 s;
    its calls happen at 0, 0.5, ... 9.5 s, and commands are clipped to the rudder limit."""
    controller = _Jump()
    state0 = [[0, 0, 0, 0.5, 0, 0]]
    closed = simulate_batch(
        "3dof", DEFAULT_BOAT, state0, t_final=10.0, dt=0.05, wind=WIND, controller=controller, record_every=10
    )
    first = simulate_batch("3dof", DEFAULT_BOAT, state0, t_final=4.0, dt=0.05, wind=WIND, delta_s=0.7)
    second = simulate_batch("3dof", DEFAULT_BOAT, first.final, t_final=6.0, dt=0.05, wind=WIND, delta_s=0.7,
                            delta_r=1.0)
    np.testing.assert_allclose(closed.final, second.final, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(controller.calls, 0.5 * np.arange(20))
    limit = DEFAULT_BOAT.limits.delta_r_max
    np.testing.assert_allclose(closed.delta_r[:, 0], np.where(closed.t >= 4.0, limit, 0.0))
    assert closed.final_delta_r[0] == pytest.approx(limit)


def test_controller_state_is_carried_by_the_engine():
    """A controller whose state counts its samples (per boat) and steers with it."""
    class Counter:
        period = 1.0

        def init(self, observation):
            return np.zeros(observation.psi.shape)

        def step(self, state, t, observation):
            return state + 1.0, Command(0.7, 0.01 * state)

    batch = simulate_batch(
        "3dof", DEFAULT_BOAT, np.zeros((2, 6)), t_final=5.0, wind=WIND, controller=Counter(), record_every=20
    )
    np.testing.assert_allclose(batch.delta_r[:, 0], 0.01 * np.array([0, 1, 2, 3, 4, 4]))


def test_means_over_the_final_window_and_history_rows():
    batch = simulate_batch(
        "4dof",
        DEFAULT_BOAT,
        np.tile([0, 0, 0, 0.5, 0, 0, 0, 0], (2, 1)),
        t_final=6.0,
        dt=0.1,
        wind=np.array([WIND, 2 * WIND]),
        delta_s=0.7,
        delta_r=[0.0, 0.05],
        record_every=1,
        mean_window=1.5,
        mean_columns=("u", "phi", "speed", "delta_r"),
    )
    assert batch.states.shape == (61, 2, 8) and batch.t[-1] == pytest.approx(6.0)
    last = slice(-15, None)
    np.testing.assert_allclose(batch.means["u"], batch.states[last, :, 3].mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(batch.means["phi"], batch.states[last, :, 6].mean(axis=0), rtol=1e-12)
    speeds = [batch.trajectory(k)["speed"][last].mean() for k in range(2)]
    np.testing.assert_allclose(batch.means["speed"], speeds, rtol=1e-12)
    np.testing.assert_allclose(batch.means["delta_r"], [0.0, 0.05])
    summary = simulate_batch("4dof", DEFAULT_BOAT, batch.states[0], t_final=6.0, dt=0.1,
                             wind=np.array([WIND, 2 * WIND]), delta_s=0.7, delta_r=[0.0, 0.05])
    assert summary.states.shape == (0, 2, 8) and summary.t.shape == (0,)
    np.testing.assert_array_equal(summary.final, batch.final)


def test_inputs_are_checked_on_entry():
    with pytest.raises(ValueError, match="multiple of dt"):
        simulate_batch("3dof", DEFAULT_BOAT, np.zeros((1, 6)), t_final=1.01, dt=0.1)
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        simulate_batch("3dof", DEFAULT_BOAT, np.zeros((1, 8)), t_final=1.0)
    with pytest.raises(ValueError, match="method"):
        simulate_batch("3dof", DEFAULT_BOAT, np.zeros((1, 6)), t_final=1.0, method="rk45")
    jump = _Jump()
    jump.period = 0.07
    with pytest.raises(ValueError, match="the controller's period"):
        simulate_batch("3dof", DEFAULT_BOAT, np.zeros((1, 6)), t_final=1.0, controller=jump)


def test_a_wind_array_changed_in_place_between_runs_is_read_again():
    """The engine splits a constant wind into components once per run, from a read-only copy of its own."""
    state0 = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0], (2, 1))
    wind = np.tile([-5.0, 0.0, 0.0], (2, 1))
    first = simulate_batch("3dof", DEFAULT_BOAT, state0, t_final=1.0, wind=wind, delta_s=0.5)
    wind[:, 1] = 3.0
    again = simulate_batch("3dof", DEFAULT_BOAT, state0, t_final=1.0, wind=wind, delta_s=0.5)
    fresh = simulate_batch("3dof", DEFAULT_BOAT, state0, t_final=1.0, wind=wind.copy(), delta_s=0.5)
    assert not np.allclose(first.final, again.final) and np.array_equal(again.final, fresh.final)
    assert np.array_equal(again.wind, wind) and again.wind is not wind

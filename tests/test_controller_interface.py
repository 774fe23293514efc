"""The one controller interface: a user's controller on every engine, the continuous-time form, missions
and sensors on the batched engine, and what a bad controller or a bad object built in Python gets."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import sailsim
from sailsim.analysis.mission import mission_summary
from sailsim.cli import main
from sailsim.control import Command, HeadingCommand
from sailsim.io import InputError, load_scenario, scenario_from_dict
from sailsim.physics.frames import namespace, wind_velocity, wrap_angle
from sailsim.presets import DEFAULT_BOAT
from sailsim.scenario import Scenario, Sensors, Solver
from sailsim.sim import Run, simulate, simulate_batch, simulate_scenarios
from sailsim.sim.sensors import CHANNELS, measure, observe, standard_normal

jax_backend = pytest.importorskip("sailsim.sim.jax_backend")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TIGHT = Solver(method="DOP853", max_step=0.1, rtol=1e-10, atol=1e-12)


class PDHeading:  # the example of sailsim.control.interface, as a user writes it
    period = 0.1                              # s: sampled at 10 Hz

    def __init__(self, psi_ref, kp=1.5, kd=0.5, delta_s=-0.8):
        self.psi_ref, self.kp, self.kd, self.delta_s = psi_ref, kp, kd, delta_s

    def init(self, observation):
        return None                           # no state

    def step(self, state, t, observation):    # positive rudder turns to starboard (clockwise)
        error = wrap_angle(observation.psi - self.psi_ref)
        return state, Command(self.delta_s, self.kp * error + self.kd * observation.r)


def reach(**changes) -> Scenario:
    """Wind 5 m/s from North, the boat 0.4 rad off its target heading West, at 1 m/s: 30 s, rows every 1 s."""
    return dataclasses.replace(scenario_from_dict({
        "boat": {"preset": "default"}, "t_final": 30.0, "output_dt": 1.0, "wind": {"speed": 5.0},
        "initial": {"psi": 1.2, "u": 1.0}}), solver=TIGHT, **changes)


def batched(engine, scenario, controller, dt=0.01, **options):
    """``scenario``'s boat on a batched ``engine`` (one boat), rows every second."""
    plant = [[scenario.initial.get(name, 0.0) for name in ("x", "y", "psi", "u", "v", "r")]]
    wind = wind_velocity(scenario.wind.speed, scenario.wind.direction)
    return engine("3dof", scenario.boat, plant, t_final=scenario.t_final, dt=dt, controller=controller,
                  wind=wind, record_every=round(1.0 / dt), **options).trajectory(0)


def test_a_user_controller_runs_unchanged_on_every_engine():
    """The ten-line PD heading hold: scipy (DOP853, rtol 1e-10), the NumPy batched engine and JAX (RK4 at
    0.01 s) agree to 1e-6 at every row; it does turn the boat onto its heading.  12 s (15 s before): the
    last 5 rows' yaw rate within 3.7e-4 rad/s (7e-5 at 15 s), the offset 0.0166 rad (the same at 15 s)."""
    scenario = reach(t_final=12.0)
    scipy = simulate(scenario, controller=PDHeading(math.pi / 2))
    numpy = batched(simulate_batch, scenario, PDHeading(math.pi / 2))
    jax = batched(jax_backend.simulate_batch_jax, scenario, PDHeading(math.pi / 2))
    assert abs(scipy["psi"][0] - math.pi / 2) > 0.3
    assert abs(scipy["psi"][-1] - math.pi / 2) < 0.02  # a proportional law: a small offset
    assert np.abs(scipy["r"][-5:]).max() < 1e-3  # settled
    for name in ("x", "y", "psi", "u", "v", "r", "delta_s", "delta_r"):
        np.testing.assert_allclose(numpy[name], scipy[name], rtol=0, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(jax[name], numpy[name], rtol=0, atol=1e-9, err_msg=name)


class PIHeading:
    """A continuous-time controller: the integral of the heading error is its state ``x``, integrated with
    the plant by every engine (the flow form)."""

    period = None

    def __init__(self, psi_ref, kp=1.0, ki=0.2):
        self.psi_ref, self.kp, self.ki = psi_ref, kp, ki

    def init(self, observation):
        xp = namespace(observation.psi)
        return xp.zeros(observation.psi.shape + (1,)), None

    def flow(self, state, t, observation):
        error = wrap_angle(observation.psi - self.psi_ref)
        return error[:, None], Command(-0.8, self.kp * error + self.ki * state[0][:, 0])


def test_a_continuous_time_controller_is_integrated_with_the_plant_on_every_engine():
    """10 s (15 s before): the heading within 0.0145 rad of its target (0.0046 rad at 15 s)."""
    scenario = reach(t_final=10.0)
    scipy = simulate(scenario, controller=PIHeading(math.pi / 2))
    numpy = batched(simulate_batch, scenario, PIHeading(math.pi / 2))
    jax = batched(jax_backend.simulate_batch_jax, scenario, PIHeading(math.pi / 2))
    assert abs(scipy["psi"][-1] - math.pi / 2) < 0.05
    for name in ("x", "y", "psi", "r", "delta_r"):
        np.testing.assert_allclose(numpy[name], scipy[name], rtol=0, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(jax[name], numpy[name], rtol=0, atol=1e-9, err_msg=name)


class Broken(PDHeading):
    def step(self, state, t, observation):
        xp = namespace(observation.psi)
        return state, Command(-0.8, xp.where(t >= 1.0, math.nan, 0.0) + 0.0 * observation.psi)


def test_a_controller_that_commands_nan_stops_its_run_on_every_engine_with_the_rows_before():
    """One boat: the run stops at the sample, saying which angle and when, its rows kept; a batch: that
    boat fails (frozen, as at a non-finite state) and a well-behaved boat beside it finishes."""
    scenario = dataclasses.replace(reach(t_final=3.0), output_dt=0.25)
    result = simulate(scenario, controller=Broken(0.0))
    assert not result.success and result.event == "command"
    assert result.message == ("controller Broken: field 'command.delta_r' = nan: expected a finite number "
                              "(rad), at t = 1 s")
    assert list(result["t"]) == [0.0, 0.25, 0.5, 0.75] and np.all(np.isfinite(result["delta_r"]))

    class BrokenFirst(PDHeading):  # boat 0 commands nan from 1 s, boat 1 never
        def step(self, state, t, observation):
            xp = namespace(observation.psi)
            first = xp.asarray([1.0, 0.0])
            return state, Command(-0.8, xp.where((t >= 1.0) & (first > 0), math.nan, 0.0))

    plant = [[scenario.initial.get(name, 0.0) for name in ("x", "y", "psi", "u", "v", "r")]] * 2
    wind = wind_velocity(scenario.wind.speed, scenario.wind.direction)
    for engine in (simulate_batch, jax_backend.simulate_batch_jax):
        batch = engine("3dof", scenario.boat, plant, t_final=3.0, dt=0.05, controller=BrokenFirst(0.0),
                       wind=wind, record_every=20)
        assert list(batch.success) == [False, True] and batch.t_failed[0] == pytest.approx(1.0)
        assert batch.trajectory(0).message == "the controller's command.delta_r was not finite at t = 1 s"
        assert np.all(np.isfinite(batch.final)) and batch.final[1, 3] > 0.5


def test_a_heading_level_controller_must_be_tracked():
    class Target(PDHeading):
        def step(self, state, t, observation):
            return state, HeadingCommand(self.psi_ref)

    with pytest.raises(TypeError, match="HeadingCommand is tracked by sailsim.control.heading_controller"):
        simulate(reach(t_final=1.0), controller=Target(0.0))


def test_objects_built_in_python_are_checked_like_files():
    with pytest.raises(InputError, match="field 'model' = '7dof': expected one of '3dof', '4dof', '6dof'"):
        simulate(Scenario(boat=DEFAULT_BOAT, model="7dof"))
    with pytest.raises(InputError, match=r"field 'boat.hull.m' = -1.0: expected a finite number > 0 \(kg\)"):
        hull = dataclasses.replace(DEFAULT_BOAT.hull, m=-1.0)
        simulate(Scenario(boat=dataclasses.replace(DEFAULT_BOAT, hull=hull)))
    with pytest.raises(InputError, match="scenario 1: field 't_final' = nan"):
        simulate_scenarios([reach(), reach(t_final=math.nan)])
    with pytest.raises(InputError, match="got a value of type int"):
        simulate(42)
    table = {"boat": {"preset": "default"}, "t_final": 2.0, "wind": {"speed": 5.0}, "initial": {"u": 1.0}}
    assert simulate(table).success  # a scenario table, as a file holds it


def test_a_run_advanced_piece_by_piece_equals_a_run_in_one_go():
    """Advanced to each guidance sample (every 0.5 s) of the upwind beat, the run is the whole run's, row for
    row; between advances the observation is the boat's and the guidance's state can be read."""
    case = dataclasses.replace(load_scenario(EXAMPLES / "upwind_beat.toml"), t_final=20.0)
    run = Run(case)
    for t in np.arange(0.5, 20.01, 0.5):
        assert run.advance(t) and run.t == pytest.approx(t)
        guidance, _ = run.hold.state  # the heading controller's z: (the guidance's state, its target)
        assert run.observation.x[0] == run.y[0, 0] and guidance.index[0] == 0
    whole, pieces = simulate(case), run.result()
    for name in whole.names:
        np.testing.assert_array_equal(pieces[name], whole[name], err_msg=name)


# ------------------------------------------------------------------------------------------- missions


def triangles(seeds, t_final=25.0):
    """The gusty triangle of the examples (4-DOF, tide), cut to ``t_final``, once per wind seed, its heading
    controller sampled at 10 Hz."""
    course = load_scenario(EXAMPLES / "gusty_course.toml")
    control = dataclasses.replace(course.control, sampling=10.0)
    return [dataclasses.replace(course, t_final=t_final, control=control,
                                wind=dataclasses.replace(course.wind, seed=seed)) for seed in seeds]


def test_a_batched_mission_equals_each_boat_run_alone():
    """Three seeds of gusty wind in one batch on the NumPy engine, and on JAX: each boat is its case run
    alone through the same engine to 1e-9 m; the batch's boats went different ways (tacks at other times):
    over 10 s their final y spread over 11.8 m and their headings part by up to 1.53 rad (37 m, 1.61 rad
    over 25 s; 41 m, 1.6 rad over 40 s)."""
    cases = triangles([1, 2, 7], t_final=10.0)
    together = simulate_scenarios(cases, dt=0.1, record_every=10)
    for k, case in enumerate(cases):
        alone = simulate_scenarios([case], dt=0.1, record_every=10)
        np.testing.assert_allclose(together.states[:, k], alone.states[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(together.outputs["mode"][:, k], alone.outputs["mode"][:, 0])
    headings = together.states[:, :, 2]
    assert np.ptp(together.final[:, 1]) > 5.0 and np.abs(headings[:, 0] - headings[:, 1]).max() > 0.5
    compiled = simulate_scenarios(cases, dt=0.1, record_every=10, backend="jax")
    np.testing.assert_allclose(compiled.states, together.states, rtol=0, atol=1e-9)


def test_a_batched_mission_sails_as_the_scipy_run():
    """A beat to a mark 30 m upwind then a reach to a second one, the heading controller at 10 Hz: batched
    (RK4 at 0.1 s) and on scipy (RK45, the paper's tolerances), the same marks, reached within a few
    seconds of each other, and the same number of tacks.  100 s: both tack at 14.5, 41.5 and 63.5 s and
    reach the marks at 68 and 90 s (the course of 50 m legs, corridor 15 m, took 150 s: 4 tacks)."""
    case = scenario_from_dict({"boat": {"preset": "default"}, "t_final": 100.0, "wind": {"speed": 5.0},
                               "initial": {"psi": 0.8, "u": 1.0}, "control": {"sampling": 10.0},
                               "mission": {"waypoints": [[30.0, 0.0], [30.0, 30.0]], "corridor": 10.0}})
    scipy = mission_summary(simulate(case))
    batch = simulate_scenarios([case], dt=0.1, record_every=5).trajectory(0)
    batch = mission_summary(dataclasses.replace(batch, scenario=case))
    assert scipy.completed and batch.completed and len(scipy.tacks) >= 2
    np.testing.assert_allclose(batch.mark_times, scipy.mark_times, atol=2.0)
    assert len(batch.tacks) == len(scipy.tacks)


def test_a_sweep_over_a_mission_runs_batched(tmp_path, capsys):
    (tmp_path / "course.toml").write_text((EXAMPLES / "gusty_course.toml").read_text().replace(
        "t_final = 360.0", "t_final = 10.0"))  # 10 s (20 s before): the same path, half the steps
    (tmp_path / "sweep.toml").write_text('base = "course.toml"\n[[axis]]\nfield = "wind.seed"\n'
                                         'values = [1, 2, 3]\n')
    assert main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(tmp_path / "out")]) == 0
    assert "3 cases in 1 chunk; run now: 3 batched (RK4, dt = 0.05 s)\n" in capsys.readouterr().out
    rows = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(rows) == 4 and all(row.endswith(",1") for row in rows[1:])


# -------------------------------------------------------------------------------------------- sensors


NOISY = Sensors(rate=10.0, seed=3, heading_std=0.02, heading_bias=0.01, yaw_rate_std=0.01, position_std=1.0,
                speed_std=0.05, wind_angle_std=0.05, wind_speed_std=0.3)


def test_noise_draws_are_standard_normal_and_independent():
    k = np.arange(200_000)
    draws = np.stack([standard_normal(5, k, c) for c in range(len(CHANNELS))])
    assert np.abs(draws.mean(axis=1)).max() < 0.01 and np.abs(draws.std(axis=1) - 1.0).max() < 0.01
    assert np.abs(np.corrcoef(draws) - np.eye(len(CHANNELS))).max() < 0.01
    assert np.abs(np.corrcoef(draws[0, 1:], draws[0, :-1])[0, 1]) < 0.01  # successive updates
    assert np.mean(np.abs(draws[0]) > 1.96) == pytest.approx(0.05, abs=0.002)
    assert not np.array_equal(standard_normal(6, k[:10], 0), draws[0, :10])


def test_the_sensors_add_their_bias_and_noise_to_what_is_observed():
    plants = np.tile([1.0, 2.0, 0.5, 1.0, 0.1, 0.0], (50_000, 1))
    truth = observe(sailsim.models.get_model("3dof"), plants, 0.0, wind_velocity(5.0, 0.0), np.zeros(3))
    seen = measure(dataclasses.replace(NOISY, seed=np.arange(50_000)), truth, 7)
    error = seen.psi - truth.psi
    assert error.mean() == pytest.approx(0.01, abs=3e-4) and error.std() == pytest.approx(0.02, rel=0.02)
    assert (seen.x - truth.x).std() == pytest.approx(1.0, rel=0.02)
    np.testing.assert_allclose(seen.twd - truth.twd, wrap_angle(seen.awa - truth.awa), atol=1e-12)
    np.testing.assert_array_equal(seen.u, truth.u)


def test_the_same_seed_gives_the_same_run_on_every_engine():
    """The Fig. 4 controller sampled at 10 Hz on noisy sensors: scipy, NumPy and JAX agree (to the
    integration error); another seed gives another run; the plant never sees the noise.  5 s (10 s before):
    NumPy within 2e-8 of scipy, JAX within 1e-16 of NumPy, the other seed's rudder 0.16 rad and the exact
    sensors' heading 0.01 rad away."""
    fig4 = load_scenario(EXAMPLES / "step_response.toml")
    case = dataclasses.replace(fig4, t_final=5.0, output_dt=1.0, sensors=NOISY, solver=TIGHT,
                               control=dataclasses.replace(fig4.control, sampling=10.0))
    scipy = simulate(case)
    numpy = simulate_scenarios([case], dt=0.01, record_every=100).trajectory(0)
    jax = simulate_scenarios([case], dt=0.01, record_every=100, backend="jax").trajectory(0)
    for name in ("x", "y", "psi", "delta_r", "c_hat"):
        np.testing.assert_allclose(numpy[name], scipy[name], rtol=0, atol=1e-6, err_msg=name)
        # XLA's log and cos (the Box-Muller draws) differ from NumPy's in the last bits: 1e-8, not 1e-9
        np.testing.assert_allclose(jax[name], numpy[name], rtol=0, atol=1e-8, err_msg=name)
    other = simulate(dataclasses.replace(case, sensors=dataclasses.replace(NOISY, seed=4)))
    exact = simulate(dataclasses.replace(case, sensors=None))
    assert np.abs(other["delta_r"] - scipy["delta_r"]).max() > 1e-3
    assert np.abs(exact["psi"] - scipy["psi"]).max() > 1e-3
    open_loop = dataclasses.replace(case, control=sailsim.scenario.OpenLoop(delta_s=-0.8))
    # the fixed-step engine takes the same steps with and without sensors: identical plants
    np.testing.assert_array_equal(simulate_scenarios([open_loop], record_every=20).states,
                                  simulate_scenarios([dataclasses.replace(open_loop, sensors=None)],
                                                     record_every=20).states)

"""Time-varying wind and current in the batched engine: agreement with the single-boat path, per-boat
series in one batch, the union-grid wind, and ``sailsim sweep`` over gust seeds run batched."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from sailsim.analysis.sweep import case_scenario, load_sweep
from sailsim.cli import main
from sailsim.control import OpenLoop
from sailsim.environment import WindSeries, wind_series
from sailsim.io import scenario_from_dict
from sailsim.physics.frames import wind_velocity
from sailsim.presets import DEFAULT_BOAT
from sailsim.sim import simulate, simulate_batch
from sailsim.sim.scenarios import batched_wind, simulate_scenarios
from sailsim.sim.straight import straight

GUSTY = {"model": "gusty", "speed": 5.0, "direction": 0.0, "seed": 3, "gust_std": 1.0, "shift_std": 0.2,
         "gust_time_constant": 3.0, "shift_time_constant": 5.0}
TIDAL = {"model": "tidal", "velocity": [0.2, 0.1], "amplitude": [0.3, -0.2], "period": 15.0, "phase": 0.5}
SCHEDULE = {"model": "schedule", "speed": 5.0, "direction": 0.0, "times": [5.0, 5.5, 12.0],
            "speeds": [6.0, 3.0, 4.0], "directions": [0.0, 0.6, 0.4]}
STEADY = {"speed": 5.0, "direction": 0.3}


def scenario(wind, current=None, t_final=20.0):
    """A heading-controlled run (10 Hz) with the single path's DOP853 at tight tolerances."""
    table = {
        "boat": {"preset": "default"},
        "t_final": t_final,
        "wind": dict(wind),
        "initial": {"psi": 1.0, "u": 1.0},
        "control": {
            "mode": "heading",
            "sampling": 10.0,
            "reference": {"times": [0.0, 4.0], "headings": [1.5, 1.0]},
        },
        "solver": {"method": "DOP853", "rtol": 1e-10, "atol": 1e-10},
    }
    if current:
        table["current"] = dict(current)
    return scenario_from_dict(table)


@pytest.mark.parametrize("wind, current", [(GUSTY, None), (STEADY, TIDAL), (SCHEDULE, None)],
                         ids=["gusty", "tidal", "schedule"])
def test_batched_time_varying_run_agrees_with_the_single_path(wind, current):
    """RK4 at dt = 0.02 s against DOP853 (rtol = atol = 1e-10), compared at the single path's output times.

    The wind is piecewise linear in time with kinks at its grid (gusty: every 1 s; schedule: 5, 5.5, 12 s),
    all on step boundaries of dt = 0.02 s, so no RK4 step straddles a kink and the agreement is that of a
    smooth problem: measured 5e-7 m in position and 2e-7 in angles and speeds (m/s, rad); the bounds are
    about four times that.  The true wind columns are the same function at the same times (rounding).
    13 s: past the schedule's last kink; the largest error is the same as over 20 s (the turn at 4 s)."""
    s = scenario(wind, current, t_final=13.0)
    single = simulate(s)
    assert single.success
    batch = simulate_scenarios([s], dt=0.02, record_every=1)
    rows = batch.trajectory(0)
    index = np.searchsorted(rows.t, single.t - 1e-9)
    assert np.allclose(rows.t[index], single.t, atol=1e-9, rtol=0.0) and len(index) == 27
    for column, tolerance in {"x": 2e-6, "y": 2e-6, "psi": 1e-6, "u": 1e-6, "v": 1e-6, "r": 1e-6,
                              "speed": 1e-6, "aws": 2e-6, "awa": 1e-6}.items():
        error = np.abs(rows[column][index] - single[column]).max()
        assert error < tolerance, (column, error)
    for column in ("tws", "twd"):
        np.testing.assert_allclose(rows[column][index], single[column], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(
        batch.final[0], [single[n][-1] for n in batch.state_names], rtol=0.0, atol=2e-6
    )


@pytest.mark.parametrize("count", [1, 2], ids=["straight-line code", "columns code"])
def test_the_batched_engine_evaluates_a_wind_once_a_time(count):
    """A wind given as a function of the time (counted) on the batched engine, one boat or two: RK4's
    second and third stages share a time, as do a step's last stage and the next step's first, so the wind
    is evaluated about once for each time it is wanted at (49 or 50 calls for 47 times over 20 steps; 82
    or 83 when every stage evaluated it)."""
    times = []

    def wind(t):
        times.append(t)
        return wind_velocity(5.0 + 0.5 * np.sin(0.3 * t), 0.1 * t)

    state0 = np.tile([0.0, 0.0, 1.0, 1.0, 0.0, 0.0], (count, 1))
    result = simulate_batch("3dof", DEFAULT_BOAT, state0, t_final=1.0, dt=0.05, wind=wind,
                            controller=OpenLoop(-0.5, 0.05))
    assert result.success.all()
    distinct = {float(t) for t in times if np.ndim(t) == 0}
    assert len(distinct) >= 41 and len(times) <= len(distinct) + 3  # 41: the 20 steps' ends and middles


def test_boats_of_different_seeds_in_one_batch_are_each_the_run_alone():
    """Four gust seeds (two with a tidal current) and a schedule in one batch: each boat's figures are its
    run alone (to rounding: the schedule is resampled onto the union grid); the JAX engine gives the same.
    6 s: past the schedule's kinks at 5 and 5.5 s, the boats 0.7 to 3.0 m on (10 s: 2.5 to 5.8 m)."""
    scenarios = [scenario({**GUSTY, "seed": k}, TIDAL if k % 2 else None, t_final=6.0) for k in range(4)] + [
        scenario(SCHEDULE, t_final=6.0)
    ]
    options = {"dt": 0.05, "mean_columns": ("speed", "aws"), "record_every": 40}
    batch = simulate_scenarios(scenarios, **options)
    assert batch.success.all() and len({round(float(x), 6) for x in batch.final[:, 0]}) == 5  # different runs
    for k, s in enumerate(scenarios):
        alone = simulate_scenarios([s], **options)
        np.testing.assert_allclose(batch.final[k], alone.final[0], rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(batch.states[:, k], alone.states[:, 0], rtol=0.0, atol=1e-12)
        for column in ("speed", "aws"):
            assert batch.means[column][k] == pytest.approx(alone.means[column][0], abs=1e-12)
    pytest.importorskip("jax")
    compiled = simulate_scenarios(scenarios, backend="jax", **options)
    np.testing.assert_allclose(compiled.final, batch.final, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(compiled.means["aws"], batch.means["aws"], rtol=0.0, atol=1e-9)


def test_winds_on_different_grids_stack_exactly_on_the_union_grid():
    winds = [
        scenario(GUSTY).wind,
        scenario({**GUSTY, "grid_dt": 0.7, "seed": 9}).wind,
        scenario(SCHEDULE).wind,
        scenario(STEADY).wind,
    ]
    stacked = batched_wind(winds, 20.0)
    for t in np.linspace(-1.0, 25.0, 263):
        expected = np.array([wind_series(w, 20.0)(float(t)) for w in winds])
        np.testing.assert_allclose(stacked(float(t)), expected, rtol=0.0, atol=1e-12)
    steady = batched_wind([scenario(STEADY).wind] * 2, 20.0)
    np.testing.assert_array_equal(steady, np.tile(wind_velocity(5.0, 0.3), (2, 1)))


def test_a_sweep_over_gust_seeds_runs_batched_and_matches_one_by_one_runs(tmp_path, capsys):
    """Three seeds of a gusty base: one batch (RK4, dt = 0.05 s, kinks of the 1 s grid on step boundaries).
    Against simulate() of each case (DOP853, 1e-10): final speed and heading error to 1e-6, and the mean
    speed over the last quarter too (the base's output_dt = 0.05 s: the single run's rows are the batch's
    step ends, the same 50 values averaged).  10 s (20 s before): measured up to 2.1e-7 (at 20 s 9e-8)."""
    base = "\n".join(
        [
            "t_final = 10.0",
            "output_dt = 0.05",
            "[boat]",
            'preset = "default"',
            "[wind]",
            *(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in GUSTY.items()),
            "[initial]",
            "psi = 1.0",
            "u = 1.0",
            "[control]",
            'mode = "heading"',
            "sampling = 10.0",
            "[control.reference]",
            "times = [0.0, 4.0]",
            "headings = [1.5, 1.0]",
            "[solver]",
            'method = "DOP853"',
            "rtol = 1e-10",
            "atol = 1e-10",
            "",
        ]
    )
    (tmp_path / "base.toml").write_text(base)
    path = tmp_path / "sweep.toml"
    path.write_text('base = "base.toml"\n[[axis]]\nfield = "wind.seed"\nvalues = [1, 2, 3]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "3 cases in 1 chunk" in out and "run now: 3 batched (RK4, dt = 0.05 s)" in out, out
    with (tmp_path / "out" / "results.csv").open() as handle:
        table = list(csv.DictReader(handle))
    sweep = load_sweep(path)
    for k, row in enumerate(table):
        s, values = case_scenario(sweep, k)
        assert values == [k + 1] and row["success"] == "1"
        single = simulate(s)
        assert float(row["final_speed"]) == pytest.approx(single["speed"][-1], abs=1e-6)
        error = math.remainder(single["psi"][-1] - 1.0, 2 * math.pi)
        assert float(row["final_heading_error"]) == pytest.approx(error, abs=1e-6)
        last = single.t > 7.5 + 1e-9
        assert last.sum() == 50
        assert float(row["mean_speed"]) == pytest.approx(np.mean(single["speed"][last]), abs=1e-6)


def test_a_series_is_linear_between_samples_held_at_the_ends_and_the_same_on_every_path():
    """One series at a float time, as a batch of one series and through the straight-line code (as one
    boat's run traces it): one formula, ``v[i] (1 - w) + v[i + 1] w``, so the same numbers bit for bit; at
    an array of times (NumPy's interp, its slope form) the same to rounding (at 1.1 s it gives 5.9, the
    formula 5.8999999999999995); the end values outside."""
    times = np.array([0.0, 1.0, 3.0, 4.0])
    series = WindSeries(times, np.array([5.0, 6.0, 4.0, 4.5]), np.array([0.0, 0.5, -0.5, 0.25]))
    t = np.array([-1.0, 0.0, 0.25, 1.0, 1.1, 2.0, 3.5, 4.0, 9.0])
    floats = np.array([series.at(float(x)) for x in t]).T
    np.testing.assert_allclose(floats[0], [5.0, 5.0, 5.25, 6.0, 5.9, 5.0, 4.25, 4.5, 4.5], rtol=1e-15)
    np.testing.assert_allclose(floats[1], [0.0, 0.0, 0.125, 0.5, 0.45, 0.0, -0.125, 0.25, 0.25], atol=1e-15)
    assert series.at(2.0) == (5.0, 0.0)
    np.testing.assert_allclose(series.at(t), floats, rtol=1e-15, atol=1e-15)
    traced = straight(series.at, 0.0)
    batch = WindSeries(times, series.speed[None], series.direction[None])
    paths = {"straight-line code": np.array([[float(v) for v in traced([float(x)])] for x in t]).T,
             "batch of one at a float": np.array([batch.at(float(x)) for x in t])[..., 0].T,
             "batch of one at the array": np.array(batch.at(t))[:, 0]}
    for name, values in paths.items():
        np.testing.assert_array_equal(values, floats, err_msg=name)

"""Runs that end early end cleanly: a capsize and sternway are events, a spent step or wall-clock budget
stops the run; each says what happened and when, keeps its rows, and exits 1; the implicit methods the
message suggests do run."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate

from sailsim.cli import main
from sailsim.io import scenario_from_dict, scenario_to_toml
from sailsim.sim import simulate, watch
from sailsim.sim.core import Loop


def scenario(**table):
    return scenario_from_dict({"boat": {"preset": "default"}, **table})


GALE = {"model": "4dof", "t_final": 60.0, "wind": {"speed": 40.0}, "initial": {"psi": math.pi / 2, "u": 1.0},
        "control": {"delta_s": -0.3}}


@pytest.mark.parametrize("engine", ["numpy", "jax"])
def test_a_gale_capsizes_the_4dof_boat_and_the_run_says_so(engine):
    """40 m/s on the beam: the heel passes 90 degrees within a second; the run stops there (not a solver
    failure) with the rows before it."""
    pytest.importorskip("jax") if engine == "jax" else None
    result = simulate(scenario(**GALE, output_dt=0.05, solver={"engine": engine}))
    assert not result.success and result.event == "capsized"
    assert result.message.startswith("capsized at t = ") and "capsize_heel" in result.message
    t_event = float(result.message.split("t = ")[1].split(" s")[0])
    assert 0.0 < t_event < 2.0 and result.t[-1] <= t_event and len(result) >= 2
    assert np.all(np.abs(result["phi"]) <= math.pi / 2 + 0.3)


def test_the_capsize_limit_is_the_boats():
    """A lower limit ends the same run earlier, at that heel."""
    low = scenario(**GALE, output_dt=0.01, boat={"preset": "default", "limits": {"capsize_heel": 0.5}})
    result = simulate(low)
    assert result.event == "capsized" and np.abs(result["phi"]).max() < 0.6


def test_sternway_past_the_models_range_is_an_event():
    """A start at 1.5 m/s of sternway, beyond the 1 m/s the model covers, ends at once; so does a start
    heeled past 90 degrees, with its first row."""
    result = simulate(scenario(t_final=20.0, wind={"speed": 3.0}, initial={"u": -1.5}))
    assert result.event == "driven astern" and "sternway_max" in result.message and list(result.t) == [0.0]
    result = simulate(scenario(model="4dof", t_final=20.0, initial={"phi": math.pi / 2 + 0.01}))
    assert result.event == "capsized" and result.message.startswith("capsized at t = 0 s")
    assert len(result) == 1


def test_a_spent_step_budget_stops_the_run_and_names_the_likely_cause(tmp_path, capsys):
    """Tolerances so tight that the steps shrink: the budget is spent at run time (a max_step too small for
    the budget is refused up front, tests/test_hostile.py)."""
    case = scenario(t_final=10.0, wind={"speed": 5.0}, initial={"psi": 1.57, "u": 1.0},
                    control={"delta_s": -0.8}, solver={"rtol": 1e-13, "atol": 1e-13, "max_steps": 200})
    result = simulate(case)
    assert result.event == "budget" and "max_steps = 200 is spent" in result.message
    assert 'method = "LSODA" or "BDF"' in result.message and 1 <= len(result) < 20
    path = tmp_path / "tight.toml"
    path.write_text(scenario_to_toml(case))
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 1
    assert "max_steps = 200 is spent" in capsys.readouterr().err
    assert (tmp_path / "out" / "trajectory.csv").read_text().count("\n") == len(result) + 1  # header, rows


def test_a_wall_clock_budget_stops_a_long_run():
    result = simulate(scenario(t_final=1e6, output_dt=1000.0, wind={"speed": 5.0},
                               solver={"engine": "numpy", "max_wall_time": 0.5, "max_steps": 10**9}))
    assert result.event == "budget" and "max_wall_time = 0.5 s is spent" in result.message
    assert len(result) >= 1


@pytest.mark.parametrize("method", ["LSODA", "BDF", "Radau"])
def test_the_implicit_methods_run_and_agree(method):
    """The methods the budget message suggests: the Fig. 4-like reach gives the RK45 trajectory."""
    base = {"t_final": 20.0, "wind": {"speed": 5.0}, "initial": {"psi": 1.2, "u": 1.0},
            "control": {"delta_s": -0.8, "delta_r": 0.02},
            "solver": {"rtol": 1e-8, "atol": 1e-10}}
    reference = simulate(scenario(**base))
    other = simulate(scenario(**{**base, "solver": {**base["solver"], "method": method}}))
    assert other.success
    np.testing.assert_allclose(other["psi"], reference["psi"], atol=1e-5)


def test_event_codes_are_per_boat():
    case = scenario(**GALE)
    loop = Loop("4dof", case.boat, case.environment, np.zeros(3), np.zeros(3), None)
    y = np.zeros((3, 8))
    y[1, 6] = 1.7  # heeled past 90 degrees
    y[2, 3] = -1.2  # sternway
    np.testing.assert_array_equal(loop.event(y), [0, 1, 2])
    assert dataclasses.replace(case.boat.limits).capsize_heel == pytest.approx(math.pi / 2)


def test_a_start_at_exactly_the_capsize_limit_is_a_capsize():
    """90 degrees of heel, the limit itself: the event at t = 0 (a start just short of it runs)."""
    for engine in ("numpy", "jax"):
        result = simulate(scenario(model="4dof", t_final=5.0, initial={"phi": math.pi / 2},
                                   solver={"engine": engine}))
        assert result.event == "capsized" and result.message.startswith("capsized at t = 0 s: heel 90 deg")
    assert simulate(scenario(model="4dof", t_final=0.5, initial={"phi": 0.3})).success


def test_h_rho_is_h_lambda_on_a_linear_problem():
    """For y' = lambda y the stiffness estimate of sailsim.sim.watch is exactly h |lambda|, whatever the
    step and the state (the two points are any two points of a linear map)."""
    lam = -50.0
    solver = scipy.integrate.RK45(lambda t, y: lam * y, 0.0, np.array([1.0, -2.0]), 1.0, first_step=0.01)
    for _ in range(5):
        solver.step()
        assert watch.h_rho(solver.h_previous, solver.K, solver.y_old, solver.y) == pytest.approx(
            solver.h_previous * abs(lam), rel=1e-9)


LIGHT = {"t_final": 20.0, "wind": {"speed": 5.0}, "initial": {"psi": math.pi / 2, "u": 1.0},
         "control": {"delta_s": -0.8, "delta_r": 0.025},
         "boat": {"preset": "default", "hull": {"m": 0.01, "m11": 0.0112, "m22": 0.0173, "J33": 0.00163,
                                                "J11": 0.00133}}}
STEP = tomllib.loads((Path(__file__).parents[1] / "examples" / "step_response.toml").read_text())
CHATTER = {**STEP,
           "control": {**STEP["control"], "k1": 1e6, "k2": 1e6, "k3": 1e6, "k4": 1e6}}
CHATTER.pop("boat")


@pytest.mark.parametrize("table, event, words", [
    (LIGHT, "stiff", "the problem is stiff"),  # a 10 g boat: its fast modes hold RK45's steps
    (CHATTER, "rough", "the error does not shrink with the step"),  # gains 1e6: the rudder chatters
    ({**LIGHT, "boat": {"preset": "default", "hull": {"J33": 1e-9}}}, "budget", "at the pace of its last"),
])
def test_what_rk45_cannot_do_well_stops_soon_alike_on_both_engines(table, event, words):
    """A run that would crawl for many minutes stops within a few thousand steps, at the same step on
    both engines, saying why and what to do; the rows before are kept."""
    numpy, jax = (simulate(scenario(**table, solver={"engine": engine})) for engine in ("numpy", "jax"))
    assert numpy.event == jax.event == event and words in numpy.message
    assert numpy.message == jax.message and len(numpy) == len(jax) >= 1
    assert numpy.t[-1] < 20.0


def test_the_remedies_the_stops_name_work():
    """LSODA does the 10 g boat, a sampled controller the high gains."""
    assert simulate(scenario(**LIGHT, solver={"method": "LSODA"})).success
    sampled = {**CHATTER, "control": {**CHATTER["control"], "sampling": 10.0}}
    assert simulate(scenario(**sampled)).success


def test_dopri5s_rule_counts_a_streak_from_every_thousandth_step_and_spares_a_cheap_finish():
    """``h rho`` past 3.25 at every step: the streak starts at accepted step 1000 and says stiff at its
    15th step, unless the run's end is fewer than COSTLY steps more away than at max_step (then it starts
    afresh); below the edge, nothing."""
    def verdicts(hr, h, t_final):
        counts, out = watch.start(), []
        for k in range(1, 1100):
            counts, verdict = watch.watch(counts, k * h, h, k, hr, (t_final, 10**9, 0.5, 1e-3))
            out.append(int(verdict))
        return out

    stiff = verdicts(3.9, 1e-3, 1e3)
    assert stiff.index(watch.STIFF) == 1013 and set(stiff[:1013]) == {watch.OK}
    assert set(verdicts(3.9, 1e-3, 5.0)) == {watch.OK}  # 3.9 s left: 3,900 steps, cheap
    assert set(verdicts(3.9, 0.5, 1e6)) == {watch.OK}  # steps of max_step: stiffness costs nothing
    assert set(verdicts(3.0, 1e-3, 1e3)) == {watch.OK}


def test_steps_far_finer_than_smooth_dynamics_need_are_rough():
    """Steps of 1e-4 s (max_step 0.5 s) with h|lambda| = 1e-4, a hundredth of what a smooth mode at rtol
    1e-3 holds them to (about 1.05): rough at the window's end though no step was rejected; h|lambda| = 1
    at the same steps is a smooth mode resolved, not rough."""
    assert watch.smooth_h_lambda(1e-3) == pytest.approx((1e-3 / 8.05e-4) ** 0.2, rel=1e-3)

    def verdicts(hr):
        counts, out = watch.start(), []
        for k in range(1, 1100):
            counts, verdict = watch.watch(counts, k * 1e-4, 1e-4, k, hr, (20.0, 10**9, 0.5, 1e-3))
            out.append(int(verdict))
        return out

    fine = verdicts(1e-4)
    assert fine.index(watch.ROUGH) == 999 and set(fine[:999]) == {watch.OK}
    assert set(verdicts(1.0)) == {watch.OK}

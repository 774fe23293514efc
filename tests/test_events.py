"""Runs that end early end cleanly: a capsize and sternway are events, a spent step or wall-clock budget
stops the run; each says what happened and when, keeps its rows, and exits 1; the implicit methods the
message suggests do run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sailsim.cli import main
from sailsim.io import scenario_from_dict, scenario_to_toml
from sailsim.sim import simulate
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

"""simulate(): output rows, actuators, failures, results; the CLI's files and exit statuses."""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sailsim
from sailsim.cli import main
from sailsim.models import MODELS, Model
from sailsim.sim import single
from sailsim.sim.single import output_times

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def scenario(text: str, tmp_path: Path) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


BASE = """
model = "3dof"
t_final = 20.0
output_dt = 0.5
[boat]
preset = "default"
[wind]
speed = 5.0
direction = 0.0
[initial]
psi = 1.5707963267948966
u = 1.0
[control]
delta_s = -0.8
delta_r = 0.05
"""


def test_output_times_are_multiples_of_output_dt():
    assert np.allclose(output_times(1.0, 0.25), [0, 0.25, 0.5, 0.75, 1.0])
    assert np.allclose(output_times(1.0, 0.3), [0, 0.3, 0.6, 0.9])
    assert len(output_times(100.0, 0.1)) == 1001


def test_simulate_writes_the_trajectory_and_a_scenario_that_reproduces_it(tmp_path):
    out = tmp_path / "out"
    assert main(["simulate", str(EXAMPLES / "beam_reach.toml"), "--out", str(out)]) == 0
    with (out / "trajectory.csv").open() as handle:
        rows = list(csv.reader(handle))
    assert rows[0][:9] == ["t", "x", "y", "psi", "u", "v", "r", "delta_s", "delta_r"]
    assert len(rows) == 1 + 201 and float(rows[-1][0]) == 100.0
    again = tmp_path / "again"
    assert main(["simulate", str(out / "scenario.toml"), "--out", str(again)]) == 0
    assert (again / "trajectory.csv").read_text() == (out / "trajectory.csv").read_text()
    assert (again / "scenario.toml").read_text() == (out / "scenario.toml").read_text()


@pytest.mark.parametrize(
    "model,extra", [("4dof", ["phi", "p"]), ("6dof", ["z", "phi", "theta", "w", "p", "q"])]
)
def test_trajectory_columns_of_each_model(tmp_path, model, extra):
    result = sailsim.simulate(sailsim.load_scenario(scenario(BASE.replace('"3dof"', f'"{model}"'), tmp_path)))
    assert result.names[:7 + len(extra)] == ["t", "x", "y", "psi", "u", "v", "r", *extra]
    assert result.success and len(result) == 41


def test_result_gives_a_dataframe(tmp_path):
    pytest.importorskip("pandas")
    result = sailsim.simulate(sailsim.load_scenario(scenario(BASE, tmp_path)))
    frame = result.to_dataframe()
    assert list(frame.columns) == result.names and np.allclose(frame["u"], result["u"])


def test_diagnostics_describe_the_wind_and_motion(tmp_path):
    result = sailsim.simulate(sailsim.load_scenario(scenario(BASE, tmp_path)))
    # heading West with the wind from North: true wind from starboard, 90 degrees off the bow
    assert result["twa"][0] == pytest.approx(-math.pi / 2) and result["tws"][0] == pytest.approx(5.0)
    assert result["speed"][0] == pytest.approx(1.0) and result["leeway"][0] == pytest.approx(0.0)
    # apparent wind at 1 m/s ahead: from starboard, drawn forward
    assert result["aws"][0] == pytest.approx(math.hypot(5.0, 1.0))
    assert result["awa"][0] == pytest.approx(-math.atan2(5.0, 1.0))


def test_servo_follows_the_command_with_its_lag_and_rate_limit(tmp_path):
    text = BASE + """
[actuators]
kind = "servo"
sail_time_constant = 0.5
sail_rate_max = 0.5
rudder_time_constant = 0.2
rudder_rate_max = inf
[solver]
max_step = 0.05
rtol = 1e-9
atol = 1e-12
"""
    text = text.replace("u = 1.0", "u = 1.0\ndelta_s = 0.0\ndelta_r = 0.0").replace(
        "output_dt = 0.5", "output_dt = 0.05"
    )
    result = sailsim.simulate(sailsim.load_scenario(scenario(text, tmp_path)))
    t, delta_s, delta_r = result.t, result["delta_s"], result["delta_r"]
    # the sail slews at its rate limit until it is within rate * tau of the command, then lags
    assert np.all(np.abs(np.diff(delta_s) / np.diff(t)) <= 0.5 + 1e-9)
    assert delta_s[10] == pytest.approx(-0.5 * t[10], rel=1e-6)
    assert delta_s[-1] == pytest.approx(-0.8, abs=1e-6)
    # the rudder is a pure first-order lag
    assert np.allclose(delta_r, 0.05 * (1 - np.exp(-t / 0.2)), atol=1e-7)


def test_a_solver_failure_exits_1_and_keeps_the_rows_before_it(tmp_path, monkeypatch, capsys):
    good = MODELS["3dof"]

    def failing_rhs(state, *args):
        dot = good.rhs(state, *args)
        return dot if state[..., 1].max() < 5.0 else dot * np.nan  # breaks down once 5 m west

    monkeypatch.setattr(
        single, "get_model", lambda name: Model(good.name, good.state_names, failing_rhs, good.kinematics)
    )
    out = tmp_path / "out"
    assert main(["simulate", str(scenario(BASE, tmp_path)), "--out", str(out)]) == 1
    error = capsys.readouterr().err
    assert "failed at t =" in error and error.count("\n") == 1
    rows = list(csv.reader((out / "trajectory.csv").open()))
    assert 3 < len(rows) - 1 < 41
    assert all(math.isfinite(float(value)) for row in rows[1:] for value in row[:9])


@pytest.mark.parametrize("text,words", [
    (BASE.replace("[wind]", "[wind]\ngust = 3.0"), ["wind.gust", "unknown"]),
    (BASE.replace('preset = "default"', '[boat.hull]\nm = -1.0'), ["boat"]),
    (BASE.replace("t_final = 20.0", "t_final = nan"), ["t_final", "nan", "s"]),
    (BASE.replace("speed = 5.0", 'speed = "fast"'), ["wind.speed", "fast", "m/s"]),
    (BASE.replace('preset = "default"', 'file = "no_such_boat.toml"'), ["boat.file", "no_such_boat.toml"]),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, text, words):
    path = scenario(text, tmp_path)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and str(path) in error and all(w in error for w in words), error


def test_negative_mass_in_a_boat_file_names_the_boat_file(tmp_path, capsys):
    boat_text = (EXAMPLES / "default_boat.toml").read_text().replace("m = 15.3", "m = -15.3")
    (tmp_path / "boat.toml").write_text(boat_text)
    path = scenario(BASE.replace('preset = "default"', 'file = "boat.toml"'), tmp_path)
    assert main(["simulate", str(path)]) == 2
    error = capsys.readouterr().err
    assert "boat.toml" in error and "hull.m" in error and "-15.3" in error and "kg" in error


def test_the_command_line_tool_prints_no_traceback(tmp_path, capfd):
    """In this process (``python -m sailsim`` is ``sys.exit(main())``; tests/test_outputs.py runs it): an
    exception out of main, what Python would print as a traceback, fails the test; its exit status and
    what it writes to the file descriptors are the command's."""
    path = scenario(BASE.replace("output_dt = 0.5", "output_dt = -1.0"), tmp_path)
    status = main(["simulate", str(path), "--out", str(tmp_path)])
    out, err = capfd.readouterr()
    assert status == 2 and "Traceback" not in err and out == ""
    assert err.count("\n") == 1 and "output_dt" in err and "-1.0" in err


def test_a_servo_run_built_in_python_is_reproduced_by_its_written_scenario(tmp_path):
    import dataclasses

    from sailsim.scenario import Actuators
    base = sailsim.load_scenario(scenario(BASE, tmp_path))
    built = dataclasses.replace(
        base, initial={"psi": math.pi / 2, "u": 1.0}, actuators=Actuators(kind="servo"), t_final=5.0
    )
    again = sailsim.load_scenario(scenario(sailsim.scenario_to_toml(built), tmp_path))
    first, second = sailsim.simulate(built), sailsim.simulate(again)
    assert first["delta_s"][0] == 0.0 and all(np.array_equal(first[n], second[n]) for n in first.names)


@pytest.mark.parametrize("model", ["4dof", "6dof"])
def test_a_boat_without_six_dof_numbers_gets_their_defaults(model):
    import dataclasses

    from sailsim.params import SixDof, Wind
    from sailsim.scenario import OpenLoop, Scenario
    bare = dataclasses.replace(sailsim.DEFAULT_BOAT, six_dof=SixDof())
    result = sailsim.simulate(
        Scenario(
            boat=bare,
            model=model,
            t_final=5.0,
            wind=Wind(5.0, 0.0),
            initial={"psi": math.pi / 2, "u": 1.0},
            control=OpenLoop(delta_s=-0.8),
        )
    )
    assert result.success and result["u"][-1] > 0.5


def test_the_engines_import_scipy_integrate_only_for_a_scipy_run():
    """``scipy.integrate`` (some 0.6 s to import) comes with the first run on scipy, not with sailsim's
    engines: a sweep's or a polar's worker, a run on the batched or JAX engines does not need it."""
    code = ("import dataclasses, sys, sailsim.sim, sailsim.analysis.sweep, sailsim.analysis.polar\n"
            "from sailsim.io import load_scenario\n"
            "before = 'scipy.integrate' in sys.modules\n"
            "scenario = dataclasses.replace(load_scenario(sys.argv[1]), t_final=1.0)\n"
            "print(before, sailsim.sim.simulate(scenario).success, 'scipy.integrate' in sys.modules)")
    run = subprocess.run([sys.executable, "-c", code, str(EXAMPLES / "beam_reach.toml")], capture_output=True,
                         text=True, check=True, env={**os.environ, "SAILSIM_ENGINE": "numpy"})
    assert run.stdout.split() == ["False", "True", "True"], run.stderr

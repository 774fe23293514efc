"""The compiled one-boat engine (``[solver] engine = "jax"``): the NumPy path's numbers on every example, the
same failures and errors, and a controller that does not trace running on NumPy under ``"auto"``."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sailsim.cli import main
from sailsim.control import Command
from sailsim.io import InputError, load_scenario
from sailsim.physics.frames import namespace
from sailsim.scenario import Replay
from sailsim.sim import simulate

pytest.importorskip("jax")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def on(engine: str, scenario, **solver):
    return dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, engine=engine, **solver))


@pytest.mark.parametrize("name", ["step_response", "beam_reach", "gusty_course"])
def test_the_compiled_engine_gives_the_numpy_path_numbers(name):
    """The same RK45 steps: every column of every row agrees far below the solver's tolerance (rtol 1e-3);
    the Fig. 4 case, an open-loop reach, and the 4-DOF gusty triangle in a tide (guidance, sensors of
    nothing: the mission's samples every 0.5 s) cut to 60 s."""
    scenario = load_scenario(EXAMPLES / f"{name}.toml")
    if name == "gusty_course":
        scenario = dataclasses.replace(scenario, t_final=60.0)
    numpy, compiled = simulate(on("numpy", scenario)), simulate(on("jax", scenario))
    assert compiled.scenario.solver.engine == "jax" and numpy.scenario.solver.engine == "numpy"
    assert compiled.names == numpy.names and len(compiled) == len(numpy)
    for column in numpy.names:
        scale = max(1.0, np.abs(numpy[column]).max())
        np.testing.assert_allclose(compiled[column], numpy[column], rtol=0, atol=1e-9 * scale, err_msg=column)


@pytest.mark.parametrize("name", ["step_response", "beam_reach"])
def test_a_replay_of_served_commands_gives_the_numpy_path_numbers(name):
    """The remote controller of ``sailsim serve`` traces: its replay (a schedule of commands: two heading
    targets taken at the same sample, angles, a later target, each stale 2 s on) agrees on both engines as
    the other controllers do; over the heading controller sampled at 20 Hz (its reference stepped at its
    own samples) and as the tracker of an open loop."""
    scenario = dataclasses.replace(load_scenario(EXAMPLES / f"{name}.toml"), t_final=12.0)
    if name == "step_response":
        scenario = dataclasses.replace(scenario, control=dataclasses.replace(scenario.control, sampling=20.0))
    commands = [(1.0, 0.95, "heading", (0.3, 0.0)), (1.0, 1.0, "heading", (0.4, 0.0)),
                (4.0, 3.97, "angles", (-0.7, 0.25)), (6.5, 6.4, "heading", (1.0, 0.0))]
    times, arrivals, kinds, values = zip(*commands)
    replay = dataclasses.replace(scenario, control=Replay(fallback=scenario.control, stale_after=2.0,
                                                          times=times, arrivals=arrivals, kinds=kinds,
                                                          values=values))
    numpy, compiled = simulate(on("numpy", replay)), simulate(on("jax", replay))
    assert compiled.scenario.solver.engine == "jax" and set(numpy["remote"]) == {0.0, 1.0, 2.0}
    assert compiled.names == numpy.names and len(compiled) == len(numpy)
    for column in numpy.names:
        scale = max(1.0, np.abs(numpy[column]).max())
        np.testing.assert_allclose(compiled[column], numpy[column], rtol=0, atol=1e-9 * scale, err_msg=column)


def test_a_run_that_breaks_down_keeps_its_rows_on_both_engines():
    """A state that overflows (a surge of 1e200 m/s): both engines stop with the same message at the same
    time and keep the same rows before it."""
    scenario = dataclasses.replace(load_scenario(EXAMPLES / "beam_reach.toml"), t_final=20.0,
                                   initial={"psi": math.pi / 2, "u": 1e200})
    numpy, compiled = simulate(on("numpy", scenario)), simulate(on("jax", scenario))
    assert not numpy.success and not compiled.success
    assert compiled.message == numpy.message and len(compiled) == len(numpy)


class NumpyOnly:
    """A controller written with NumPy calls that JAX cannot trace (``float()`` of the heading)."""

    period = 0.5

    def init(self, observation):
        return None

    def step(self, state, t, observation):
        return state, Command(-0.8, 0.1 if float(observation.psi[0]) > math.pi / 2 else -0.1)


def test_a_controller_that_does_not_trace_runs_on_numpy_under_auto(tmp_path):
    scenario = dataclasses.replace(load_scenario(EXAMPLES / "beam_reach.toml"), t_final=5.0)
    result = simulate(on("auto", scenario), controller=NumpyOnly())
    assert result.success and result.scenario.solver.engine == "numpy"
    assert result["delta_r"].max() == pytest.approx(0.1) or result["delta_r"].min() == pytest.approx(-0.1)
    with pytest.raises(Exception, match="(?i)tracer|concret"):
        simulate(on("jax", scenario), controller=NumpyOnly())


def test_a_nan_command_stops_the_compiled_run_as_the_numpy_one():
    class Broken(NumpyOnly):
        def step(self, state, t, observation):
            xp = namespace(observation.psi)
            return state, Command(-0.8, xp.where(t >= 1.0, math.nan, 0.0) + 0.0 * observation.psi)

    scenario = dataclasses.replace(load_scenario(EXAMPLES / "beam_reach.toml"), t_final=3.0)
    jax, numpy = (simulate(on(engine, scenario), controller=Broken()) for engine in ("jax", "numpy"))
    assert jax.scenario.solver.engine == "jax" and not jax.success and jax.event == "command"
    assert jax.message == numpy.message == ("controller Broken: field 'command.delta_r' = nan: expected a "
                                            "finite number (rad), at t = 1 s")
    np.testing.assert_allclose(jax["x"], numpy["x"], rtol=0, atol=1e-9)


def test_the_resolved_scenario_says_which_engine_ran(tmp_path, monkeypatch):
    monkeypatch.setenv("SAILSIM_ENGINE", "auto")
    assert main(["simulate", str(EXAMPLES / "beam_reach.toml"), "--out", str(tmp_path)]) == 0
    assert 'engine = "jax"' in (tmp_path / "scenario.toml").read_text()
    with pytest.raises(InputError, match="solver.engine"):
        simulate(on("jax", load_scenario(EXAMPLES / "beam_reach.toml"), method="DOP853"))

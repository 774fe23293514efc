"""Figures: written headless, non-empty PNG files; matplotlib stays out of ``import sailsim``."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sailsim.analysis.polar import Polar
from sailsim.analysis.step_response import step_metrics, step_scenario
from sailsim.cli import main
from sailsim.io import load_scenario
from sailsim.plot import _wind_label, plot_polar, plot_step_response, plot_track
from sailsim.sim import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PNG = b"\x89PNG\r\n\x1a\n"


def is_png(path: Path) -> bool:
    data = path.read_bytes()
    return data.startswith(PNG) and len(data) > 10_000  # a drawn figure, not an empty canvas


@pytest.fixture(scope="module")
def short_step():
    return simulate(step_scenario(times=(0.0, 5.0), t_final=15.0))


@pytest.fixture(scope="module")
def flat_track(short_step, tmp_path_factory):
    """The track plot of the 3-DOF step (no heel), drawn once for the two tests that look at it."""
    return plot_track(short_step, tmp_path_factory.mktemp("track") / "track.png")


def test_track_plot(flat_track):
    assert is_png(flat_track)


def test_step_response_plot(tmp_path, short_step):
    assert is_png(plot_step_response(short_step, tmp_path / "step.png", step_metrics(short_step)))


def polar_with_runs(speeds=(5.0,)) -> Polar:
    twa = np.radians(np.arange(0.0, 181.0, 30.0))
    sails = np.radians([20.0, 60.0])
    rows = [(s, a, d) for s in speeds for a in twa for d in sails]
    tws, angle, sail = (np.array(x) for x in zip(*rows))
    speed = 0.3 * tws * np.sin(angle / 2) * np.cos(sail - angle / 3)
    cases = {"tws": tws, "twa": angle, "sail": sail, "speed": speed, "valid": (angle > 0.5).astype(float)}
    best = speed.reshape(-1, 2).max(axis=1) * (angle[::2] > 0.5)
    columns = {"tws": tws[::2], "twa": angle[::2], "speed": best}
    return Polar(columns=columns, cases=cases)


def test_polar_plot_with_sail_curves_and_the_optimal_polar(tmp_path):
    polar = polar_with_runs()
    assert is_png(plot_polar(polar, tmp_path / "polar.png", optimal=polar))


def test_polar_plot_of_several_wind_speeds(tmp_path):
    assert is_png(plot_polar(polar_with_runs((3.0, 5.0, 7.0)), tmp_path / "polar.png"))


def test_simulate_plot_option_draws_the_track(tmp_path):
    out = tmp_path / "out"
    assert main(["simulate", str(EXAMPLES / "beam_reach.toml"), "--out", str(out), "--plot"]) == 0
    assert is_png(out / "track.png")
    assert load_scenario(out / "scenario.toml").wind.speed == 5.0


def test_importing_sailsim_does_not_import_matplotlib():
    code = "import sys, sailsim, sailsim.cli; print('matplotlib' in sys.modules)"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "False"



def png_size(path: Path) -> tuple[int, int]:
    """Width and height (px) from the PNG header."""
    data = path.read_bytes()
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_a_heeling_model_plots_the_heel_below_the_track(tmp_path, flat_track):
    heeled = simulate(step_scenario(model="4dof", times=(0.0, 5.0), t_final=15.0))
    tall = plot_track(heeled, tmp_path / "4dof.png")
    assert is_png(tall) and png_size(tall)[1] > png_size(flat_track)[1]
    assert is_png(plot_step_response(heeled, tmp_path / "step.png"))


def test_the_wind_arrow_says_when_the_wind_changes():
    steady = simulate(step_scenario(times=(0.0,), headings=(1.5,), t_final=5.0))
    assert _wind_label(steady) == "true wind 5.0 m/s (arrow: where it blows)"
    gusty = load_scenario(EXAMPLES / "gusty_course.toml")
    label = _wind_label(simulate(dataclasses.replace(gusty, t_final=5.0)))  # gusts change it within 5 s
    assert label.startswith("true wind at t = 0: ") and "over the run" in label

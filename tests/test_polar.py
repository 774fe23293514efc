"""Section 5, Fig. 3: the speed polar by simulation, its files, the progress bar and the commands."""

from __future__ import annotations

import dataclasses
import io
import math
import multiprocessing

import numpy as np
import pytest

from sailsim.analysis.polar import (
    KNOT,
    Polar,
    PolarOptions,
    key_figures,
    read_table,
    speed_polar,
    write_table,
)
from sailsim.cli import main
from sailsim.cli import reproduce as reproduce_command
from sailsim.cli.progress import ProgressBar
from sailsim.presets import DEFAULT_BOAT

SERIAL = PolarOptions(workers=1)
pytestmark = pytest.mark.xdist_group("polar")  # one worker: the coarse polar computed once


@pytest.fixture(scope="module")
def coarse():
    """0 to 180 deg every 45 deg, three leeward sail angles, 5 m/s: 15 runs of 30 s."""
    return speed_polar(DEFAULT_BOAT, [5.0], np.radians([0, 45, 90, 135, 180]), np.radians([15, 45, 75]),
                       options=SERIAL)


def test_head_to_wind_the_boat_makes_no_way(coarse):
    at = coarse.cases["twa"] == 0.0
    assert coarse["speed"][0] == 0.0 and coarse["sailable"][0] == 0.0
    # every run head to wind either loses its heading or has no forward speed worth the name
    assert np.all((coarse.cases["held"][at] == 0) | (coarse.cases["u"][at] < 0.05))


def test_the_boat_sails_from_some_angle_on_and_fastest_off_the_wind(coarse):
    speed, twa = coarse["speed"], coarse["twa"]
    assert np.all(speed[twa >= math.radians(45)] > 0.5)  # m/s: close-hauled on, it sails
    assert twa[np.argmax(speed)] >= math.radians(90)  # best speed off the wind (the paper: downwind)
    assert np.all(coarse["sailable"][1:] == 1.0)
    # the sail is on the leeward side: the wind from port (twa > 0) swings the boom to starboard
    assert np.all(coarse["delta_s"][1:] > 0)


def test_wind_from_either_side_gives_the_mirrored_polar():
    polar = speed_polar(DEFAULT_BOAT, [5.0], np.radians([-60.0, 60.0]), np.radians([30.0]),
                        options=dataclasses.replace(SERIAL, t_final=20.0, window=5.0))
    assert polar["speed"][0] == pytest.approx(polar["speed"][1], rel=1e-9)
    for name in ("delta_s", "leeway", "delta_r"):
        assert polar[name][0] == pytest.approx(-polar[name][1], rel=1e-9, abs=1e-12)


def test_the_optimal_sail_rule_is_about_as_good_as_the_best_fixed_sail(coarse):
    optimal = speed_polar(DEFAULT_BOAT, [5.0], np.radians([90.0, 135.0]), "optimal", options=SERIAL)
    fixed = coarse["speed"][2:4]
    assert np.all(optimal["speed"] >= 0.97 * fixed)
    assert np.all(np.isnan(optimal.cases["sail"]))


def test_a_run_too_short_to_settle_is_not_steady_and_does_not_count():
    polar = speed_polar(DEFAULT_BOAT, [5.0], [math.radians(90.0)], [math.radians(45.0)],
                        options=dataclasses.replace(SERIAL, t_final=4.0, window=1.0))
    assert polar.cases["steady"][0] == 0 and polar.cases["valid"][0] == 0
    assert polar["speed"][0] == 0.0 and math.isnan(polar["delta_s"][0])


def test_a_window_without_rows_is_refused():
    with pytest.raises(ValueError, match="window"):
        speed_polar(
            DEFAULT_BOAT, [5.0], [1.0], [0.5], options=dataclasses.replace(SERIAL, t_final=2.0, window=0.5)
        )


def test_the_batched_engine_gives_the_scipy_polar():
    """Both engines on a small grid, judged by the same criterion: speeds within 1 %, the same flags."""
    args = (DEFAULT_BOAT, [5.0], np.radians([0.0, 30.0, 60.0, 120.0, 180.0]), np.radians([15.0, 60.0]))
    options = dataclasses.replace(SERIAL, t_final=20.0, window=5.0)
    batched = speed_polar(*args, options=options)
    scipy = speed_polar(*args, options=dataclasses.replace(options, engine="scipy"))
    for name in ("steady", "held", "valid"):
        np.testing.assert_array_equal(batched.cases[name], scipy.cases[name])
    np.testing.assert_array_equal(batched["sailable"], scipy["sailable"])
    assert batched["sailable"].sum() >= 3  # the grid has sailable points
    np.testing.assert_allclose(batched.cases["speed"], scipy.cases["speed"], rtol=0.01, atol=1e-3)
    np.testing.assert_allclose(batched["speed"], scipy["speed"], rtol=0.01)


def test_cases_the_batched_engine_cannot_run_go_to_scipy():
    """An output_dt that is no multiple of dt: the batched engine cannot give the rows; scipy runs them."""
    args = (DEFAULT_BOAT, [5.0], [math.radians(90.0)], [math.radians(45.0)])
    options = dataclasses.replace(SERIAL, t_final=8.0, window=2.0)
    odd = speed_polar(*args, options=dataclasses.replace(options, dt=0.3))
    scipy = speed_polar(*args, options=dataclasses.replace(options, engine="scipy"))
    for name in odd.cases:
        np.testing.assert_array_equal(odd.cases[name], scipy.cases[name])
    with pytest.raises(ValueError, match="engine"):
        speed_polar(*args, options=dataclasses.replace(options, engine="euler"))


@pytest.fixture
def preloaded_forkserver():
    """The pool's workers fork from multiprocessing's forkserver (the polar's start method); started
    after this, it imports sailsim's polar first, so that each pool's workers need not import it again
    (1 to 2 s a pool here).  The list is tests/test_sweep_dask.py's: a process has one forkserver, with
    the list set last before it started; a running one keeps its own."""
    multiprocessing.get_context("forkserver").set_forkserver_preload(
        ["distributed", "sailsim.analysis.sweep", "sailsim.analysis.polar"])


@pytest.mark.usefixtures("preloaded_forkserver")
def test_processes_give_the_serial_result():
    args = (DEFAULT_BOAT, [4.0], np.radians([50.0, 120.0]), np.radians([30.0]))
    options = dataclasses.replace(SERIAL, t_final=10.0, window=2.5, engine="scipy")
    serial = speed_polar(*args, options=options)
    pooled = speed_polar(*args, options=dataclasses.replace(options, workers=2))
    for name in serial.cases:
        np.testing.assert_array_equal(serial.cases[name], pooled.cases[name])


def synthetic() -> Polar:
    """Two wind speeds (3, 7 m/s) x three angles, speeds with many digits."""
    tws = np.repeat([3.0, 7.0], 3)
    twa = np.tile(np.radians([0.0, 52.5, 150.0]), 2)
    speed = np.array([0.0, 0.61234, 0.98765, 0.0, 1.23456, 1.87654])
    nan = np.full(6, np.nan)
    return Polar(columns={"tws": tws, "twa": twa, "speed": speed, "delta_s": nan, "leeway": nan,
                          "delta_r": nan, "heading_error": nan, "sailable": (speed > 0).astype(float)})


def test_the_sailing_software_table_parses_back_to_the_same_numbers(tmp_path):
    polar = synthetic()
    path = write_table(tmp_path / "polar.pol", polar)
    assert path.read_text().splitlines()[0].split("\t") == ["TWA\\TWS", f"{3 / KNOT:.2f}", f"{7 / KNOT:.2f}"]
    tws_kn, twa_deg, speed_kn = read_table(path)
    tws, twa, speed = polar.grid()
    np.testing.assert_allclose(tws_kn, tws / KNOT, atol=0.005)  # written with 2 decimals
    np.testing.assert_allclose(twa_deg, np.degrees(twa), atol=0.05)  # 1 decimal
    np.testing.assert_allclose(speed_kn, speed / KNOT, atol=0.005)  # 2 decimals
    assert speed_kn.shape == (3, 2)


def test_the_table_reader_takes_the_other_usual_headers_and_rejects_others(tmp_path):
    path = tmp_path / "other.csv"
    path.write_text("twa/tws;6;8\n45;4.1;5.0\n90;5.2;6.3\n")
    tws, twa, speed = read_table(path)
    np.testing.assert_array_equal(tws, [6, 8])
    np.testing.assert_array_equal(twa, [45, 90])
    np.testing.assert_array_equal(speed, [[4.1, 5.0], [5.2, 6.3]])
    path.write_text("angle,6,8\n45,4.1,5.0\n")
    with pytest.raises(ValueError, match="not a polar table"):
        read_table(path)


def test_key_figures_of_a_polar():
    (slow, fast) = key_figures(synthetic())
    assert slow["tws"] == 3.0 and slow["best_speed"] == 0.98765
    assert slow["best_twa"] == pytest.approx(math.radians(150.0))
    assert fast["closest_twa"] == pytest.approx(math.radians(52.5))


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_the_progress_bar_draws_on_a_terminal_only():
    quiet = io.StringIO()
    with ProgressBar("polar", stream=quiet) as bar:
        bar(1, 2)
    assert quiet.getvalue() == ""
    terminal = _Terminal()
    with ProgressBar("polar", stream=terminal, width=10) as bar:
        bar(1, 2)
        bar(2, 2)
    text = terminal.getvalue()
    assert "\rpolar [#####.....] 1/2" in text and "[##########] 2/2" in text and text.endswith("\n")


def test_polar_command_writes_its_files(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["polar", "--tws", "4,6", "--twa-step-deg", "90", "--sail-step-deg", "45", "--t-final", "8",
                 "--workers", "1", "--engine", "scipy", "--out", str(out)]) == 0
    for name in ("polar.csv", "polar_optimal.csv", "polar_cases.csv", "polar.pol", "polar.png"):
        assert (out / name).stat().st_size > 0
    tws_kn, twa_deg, _ = read_table(out / "polar.pol")
    np.testing.assert_allclose(tws_kn, np.array([4.0, 6.0]) / KNOT, atol=0.005)
    np.testing.assert_array_equal(twa_deg, [0.0, 90.0, 180.0])
    assert "best speed" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["--tws", "-1"], ["--twa-step-deg", "x"], ["--sail-step-deg", "0"],
                                  ["--boat", "missing.toml"], ["--workers", "0"], ["--t-final", "2"],
                                  ["--engine", "euler"]])
def test_polar_command_rejects_bad_values_with_status_2(tmp_path, argv, capsys):
    try:
        status = main(["polar", *argv, "--out", str(tmp_path)])
    except SystemExit as exit_:  # argparse's own errors
        status = exit_.code
    assert status == 2
    assert "error" in capsys.readouterr().err


def test_reproduce_writes_every_file_and_the_summary(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(reproduce_command, "TWA_STEP_DEG", 90.0)  # a coarse grid keeps the test short
    monkeypatch.setattr(reproduce_command, "SAIL_STEP_DEG", 45.0)
    # runs of 12 s, not 30: the files and the summary are what is checked (0.6 s less); the polar is the
    # same, 0 and 1.62 m/s to 1.63 at 30 s at 90 deg, 1.78 at 180 deg
    monkeypatch.setattr(reproduce_command, "PolarOptions",
                        lambda: PolarOptions(t_final=12.0, window=3.0))
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--workers", "1"]) == 0
    for name in (
        "summary.md",
        "step_response.csv",
        "step_response.png",
        "polar.csv",
        "polar.pol",
        "polar.png",
    ):
        assert (out / name).stat().st_size > 0
    summary = (out / "summary.md").read_text()
    assert "best speed" in summary and "overshoot" in summary and "settling time" in summary
    assert "Each run: 12 s" in summary  # the options the polar ran with

"""``sailsim polar --method equilibrium``: the steady-state polar against the simulated one."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np

from sailsim.analysis.equilibrium import equilibrium_polar, steady_polar
from sailsim.analysis.polar import PolarOptions, speed_polar
from sailsim.cli import main
from sailsim.presets import DEFAULT_BOAT

TWS, TWA, SAILS = [3.0, 6.0], np.radians([45.0, 90.0, 150.0]), np.radians([15.0, 30.0, 60.0, 90.0])


def test_equilibrium_polar_agrees_with_the_simulated_polar_within_2_percent():
    """Same boat, wind speeds, angles and sail grid; the simulated runs last 50 s with the disturbance
    estimate on (k4 = 0.2), so that they settle on the reference heading (with the paper's k4 = 0 the boat
    sails a few degrees off it, and the speed of the angle it sails, not of the one asked).  Where both
    polars have the point, the speeds agree within 2 % (0.44 % at most at 50 s, 0.21 % at 60 s, 0.96 % at
    40 s, 1.97 % at 30 s); the refined sail angle only adds speed."""
    options = dataclasses.replace(PolarOptions(), t_final=50.0, window=12.5, k4=0.2, workers=1)
    simulated = speed_polar(DEFAULT_BOAT, TWS, TWA, SAILS, options=options)
    steady = steady_polar(DEFAULT_BOAT, TWS, TWA, sail_angles=SAILS, zooms=0)
    both = (simulated["sailable"] > 0) & steady.sailable.ravel()
    assert both.sum() >= 5
    np.testing.assert_allclose(simulated["speed"][both], steady.speed.ravel()[both], rtol=0.02)
    refined = equilibrium_polar(DEFAULT_BOAT, TWS, TWA, sail_angles=SAILS)
    assert np.all(refined["speed"][both] >= 0.98 * simulated["speed"][both])
    assert np.all(refined["speed"] >= steady.speed.ravel() - 1e-12)


def test_polar_command_with_the_equilibrium_method(tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        main(["polar", "--method", "equilibrium", "--tws", "4,6", "--twa-step-deg", "30", "--out", str(out)])
        == 0
    )
    with (out / "polar.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * 7 and {name for name in rows[0]} >= {"tws", "twa", "speed", "sailable"}
    names = sorted(p.name for p in out.iterdir())
    assert names == [".sailsim-outputs", "polar.csv", "polar.png", "polar.pol"]
    assert "equilibrium, tws 6 m/s: best speed" in capsys.readouterr().out
    assert main(["polar", "--method", "equilibrium", "--model", "4dof", "--out", str(out)]) == 2
    assert "field '--model' = '4dof': expected '3dof' with --method equilibrium" in capsys.readouterr().err

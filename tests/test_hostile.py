"""What hostile input found (issue 16), at the file boundary: numbers out of a float's range and values no
user could defend give the one-line error (exit 2, nothing written), and a sample of the campaign of
``benchmarks/hostile_campaign.py`` run in-process finds no defect."""

from __future__ import annotations

import importlib.util
import math
import sys
from collections import defaultdict
from pathlib import Path

import pytest

from sailsim.analysis.sweep import MAX_AXIS_VALUES, load_sweep
from sailsim.cli import main
from sailsim.io import InputError, load_boat, read_toml, scenario_from_dict, shown

ROOT = Path(__file__).resolve().parents[1]
HUGE = 10**399  # 400 digits
REACH = """t_final = 20.0
[boat]
preset = "default"
[wind]
speed = 5.0
[initial]
psi = 1.5707963267948966
u = 1.0
[control]
delta_s = -0.8
"""


def _campaign():
    spec = importlib.util.spec_from_file_location(
        "hostile_campaign", ROOT / "benchmarks" / "hostile_campaign.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def run_cli(argv, capsys) -> tuple[int, list[str]]:
    """The exit status of ``sailsim ARGV`` and the lines it wrote on stderr."""
    status = main(argv)
    return status, capsys.readouterr().err.splitlines()


def assert_refused(argv, out: Path, parts, capsys) -> str:
    """``sailsim ARGV`` exits 2 with one line on stderr holding every string of ``parts``, and writes nothing
    into ``out``."""
    status, lines = run_cli([*argv, "--out", str(out)], capsys)
    assert status == 2 and len(lines) == 1 and lines[0].startswith("sailsim: error: "), lines
    for part in parts:
        assert part in lines[0], (part, lines[0])
    assert not out.exists()
    return lines[0]


# ---------------------------------------------------------------------------------------------- class 1


def test_shown_abbreviates_huge_values():
    assert shown(HUGE) == "1.00000e+399 (an integer of 400 digits)"
    assert shown(-(10**4999) * 7) == "-7.00000e+4999 (an integer of 5000 digits)"  # past str()'s 4300 digits
    assert shown(99999999999999999999) == "99999999999999999999"  # 20 digits: whole
    assert shown(10**20) == "1.00000e+20 (an integer of 21 digits)"
    assert shown(list(range(1000))).endswith("... (1000 items)") and len(shown(list(range(1000)))) < 130
    assert shown("x" * 500).endswith("... (502 characters)")
    assert shown(1e308) == "1e+308" and shown("abc") == "'abc'"


@pytest.mark.parametrize(
    "table, field, unit",
    [
        ({"wind": {"speed": HUGE}}, "wind.speed", "(m/s)"),
        ({"initial": {"u": -HUGE}}, "initial.u", "(m/s)"),
        (
            {"control": {"mode": "heading", "k1": HUGE, "reference": {"times": [0.0], "headings": [0.0]}}},
            "control.k1",
            "(1/s)",
        ),
        (
            {
                "control": {
                    "mode": "heading",
                    "sampling": HUGE,
                    "reference": {"times": [0.0], "headings": [0.0]},
                }
            },
            "control.sampling",
            "(Hz)",
        ),
        (
            {"boat": {"preset": "default", "hull": {"resistance_linear": [HUGE, 0.0, 0.0]}}},
            "boat.hull.resistance_linear[0]",
            "(N s/m)",
        ),
        ({"solver": {"max_steps": HUGE}}, "solver.max_steps", "an integer"),
        ({"wind": {"model": "gusty", "seed": HUGE}}, "wind.seed", "an integer"),
    ],
)
def test_an_integer_out_of_a_floats_range_is_the_usual_error(table, field, unit):
    with pytest.raises(InputError) as info:
        scenario_from_dict({"boat": {"preset": "default"}, **table}, "case.toml")
    error = info.value
    assert (error.file, error.field) == ("case.toml", field) and abs(error.value) == HUGE
    message = str(error)
    assert "\n" not in message and unit in error.expected
    assert f"field '{field}' = " in message and "(an integer of 400 digits)" in message and len(message) < 200


def test_an_integer_out_of_range_in_each_kind_of_file(tmp_path, capsys):
    """Scenario, boat and sweep files: exit 2, a line naming file, field, value and unit; nothing on disk."""
    scenario = tmp_path / "reach.toml"
    scenario.write_text(REACH.replace("speed = 5.0", f"speed = {HUGE}"))
    assert_refused(
        ["simulate", str(scenario)],
        tmp_path / "a",
        [f"{scenario}: field 'wind.speed' = 1.00000e+399 (an integer of 400 digits)", "(m/s)"],
        capsys,
    )
    boat = tmp_path / "boat.toml"
    boat.write_text(f'name = "huge"\nbase = "default"\n[hull]\nm = {HUGE}\n')
    (tmp_path / "boat_reach.toml").write_text(REACH.replace('preset = "default"', 'file = "boat.toml"'))
    assert_refused(
        ["simulate", str(tmp_path / "boat_reach.toml")],
        tmp_path / "b",
        [f"{boat}: field 'hull.m' = 1.00000e+399", "(kg)"],
        capsys,
    )
    with pytest.raises(InputError) as info:
        load_boat(boat)
    assert info.value.field == "hull.m" and info.value.value == HUGE
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'base = "reach.toml"\n[[axis]]\nfield = "wind.speed"\nvalues = [1.0, {HUGE}]\n')
    scenario.write_text(REACH)
    assert_refused(
        ["sweep", str(sweep)],
        tmp_path / "c",
        [f"{sweep}: field 'wind.speed' = 1.00000e+399", "(m/s)"],
        capsys,
    )
    sweep.write_text(
        f'base = "reach.toml"\n[[axis]]\nfield = "wind.speed"\nstart = 1.0\nstop = 2.0\nnum = {HUGE}\n'
    )
    assert_refused(["sweep", str(sweep)], tmp_path / "d", ["field 'axis[0].num' = 1.00000e+399"], capsys)


def test_an_integer_too_long_for_python_is_invalid_toml(tmp_path, capsys):
    """5000 digits: more than Python turns into an integer; the TOML reader's error, on one line."""
    path = tmp_path / "long.toml"
    path.write_text(REACH.replace("speed = 5.0", "speed = " + "9" * 5000))
    with pytest.raises(InputError) as info:
        read_toml(path)
    assert "invalid TOML" in str(info.value) and "5000 digits" in str(info.value)
    assert "set_int_max_str_digits" not in str(info.value)
    assert_refused(["simulate", str(path)], tmp_path / "out", ["invalid TOML", "5000 digits"], capsys)


# ---------------------------------------------------------------------------------------------- class 4


@pytest.mark.parametrize(
    "table, field, expected",
    [
        ({"solver": {"max_step": 1e-5}}, "solver.max_step", "a step >= 2e-05 s"),
        ({"t_final": 1e7, "output_dt": 1e3}, "solver.max_step", "a step >= 10 s"),
        (
            {
                "control": {
                    "mode": "heading",
                    "sampling": 1e9,
                    "reference": {"times": [0.0], "headings": [0.0]},
                }
            },
            "control.sampling",
            "a rate <= 5e+04 Hz",
        ),
        ({"sensors": {"rate": 1e6}}, "sensors.rate", "a rate <= 5e+04 Hz"),
        ({"mission": {"waypoints": [[100.0, 0.0]], "rate": 1e9}}, "mission.rate", "a rate <= 5e+04 Hz"),
        (
            {"wind": {"model": "gusty", "speed": 5.0, "grid_dt": 1e-6}},
            "wind.grid_dt",
            "a grid step >= 2e-05 s",
        ),
        ({"control": {"mode": "replay", "period": 1e-9}}, "control.period", "a period >= 2e-05 s"),
        ({"current": {"model": "tidal", "period": 1e-9}}, "current.period", "a period >= 2e-05 s"),
        ({"sensors": {"seed": 2**64}}, "sensors.seed", "an integer, from 0 to 2^64 - 1"),
    ],
)
def test_a_run_that_would_spend_its_budget_for_certain_is_refused(table, field, expected):
    """Steps of at most max_step, samples and wind grid points: more than [solver] max_steps of any (the
    run would stop at its budget, after hours) is refused before the run; a raised budget lets it run."""
    scenario = {"t_final": 20.0, "boat": {"preset": "default"}, **table}
    with pytest.raises(InputError) as info:
        scenario_from_dict(scenario)
    assert info.value.field == field and info.value.expected.startswith(expected), info.value.expected
    assert "\n" not in str(info.value)
    if field != "sensors.seed":
        scenario_from_dict({**scenario, "solver": {**table.get("solver", {}), "max_steps": 10**12}})


def test_the_issues_max_step_is_refused_before_the_run(tmp_path, capsys):
    """``max_step = 1e-300`` ran for hours within its budget: exit 2 at once, nothing on disk."""
    path = tmp_path / "tiny.toml"
    path.write_text(REACH + "[solver]\nmax_step = 1e-300\n")
    assert_refused(
        ["simulate", str(path)],
        tmp_path / "out",
        [f"{path}: field 'solver.max_step' = 1e-300: expected a step >= 2e-05 s", "max_steps = 1000000"],
        capsys,
    )


@pytest.mark.parametrize(
    "table, field, expected",
    [
        ({"control": {"delta_s": 1e308}}, "control.delta_s", "an angle in [-1.5708, 1.5708] (rad)"),
        ({"control": {"delta_r": -0.7}}, "control.delta_r", "an angle in [-0.610865, 0.610865] (rad)"),
        (
            {"control": {"mode": "heading", "sail": 2.0, "reference": {"times": [0.0], "headings": [0.0]}}},
            "control.sail",
            "an angle in [-1.5708, 1.5708] (rad)",
        ),
        (
            {"actuators": {"kind": "servo"}, "initial": {"delta_r": 1.0}},
            "initial.delta_r",
            "an angle in [-0.6",
        ),
        (
            {"boat": {"preset": "default", "limits": {"delta_s_max": 0.5}}, "control": {"delta_s": -0.8}},
            "control.delta_s",
            "an angle in [-0.5, 0.5] (rad)",
        ),
    ],
)
def test_a_fixed_angle_past_the_actuators_travel_is_refused(table, field, expected):
    """It used to be clipped to the travel without a word (``delta_s = 1e308`` sailed at 90 degrees)."""
    with pytest.raises(InputError) as info:
        scenario_from_dict({"boat": {"preset": "default"}, **table})
    assert info.value.field == field and info.value.expected.startswith(expected), info.value.expected


def test_a_fixed_angle_at_the_travel_runs(tmp_path, capsys):
    path = tmp_path / "full.toml"
    path.write_text(
        REACH.replace("delta_s = -0.8", "delta_s = -1.5707963267948966\ndelta_r = 0.6108652381980153")
    )
    status, lines = run_cli(["simulate", str(path), "--out", str(tmp_path / "out")], capsys)
    assert status == 0 and lines == [] and (tmp_path / "out" / "trajectory.csv").is_file()
    path.write_text(REACH.replace("delta_s = -0.8", "delta_s = 1e308"))
    assert_refused(
        ["simulate", str(path)], tmp_path / "refused", [f"{path}: field 'control.delta_s' = 1e+308"], capsys
    )


@pytest.mark.parametrize(
    "solver, field, expected",
    [
        ({"rtol": 1e-300}, "solver.rtol", "a number in [2.22e-14, 1)"),
        ({"rtol": 1.0}, "solver.rtol", "a number in [2.22e-14, 1)"),
        ({"atol": 1e308}, "solver.atol", "a number in (0, 1)"),
    ],
)
def test_tolerances_that_mean_nothing_are_refused(solver, field, expected):
    """scipy raised an rtol below 100 epsilons to that with a warning; an atol of 1e308 (no error control)
    sailed the boat astern at 7.8 m/s."""
    with pytest.raises(InputError) as info:
        scenario_from_dict({"boat": {"preset": "default"}, "solver": solver})
    assert info.value.field == field and info.value.expected.startswith(expected)
    scenario_from_dict({"boat": {"preset": "default"}, "solver": {"rtol": 2.3e-14, "atol": 0.5}})


def test_seeds_up_to_64_bits_run():
    scenario = scenario_from_dict(
        {"t_final": 1.0, "boat": {"preset": "default"}, "sensors": {"seed": 2**64 - 1, "heading_std": 0.1}}
    )
    assert scenario.sensors.seed == 2**64 - 1


def _sweep(tmp_path, text: str) -> Path:
    (tmp_path / "reach.toml").write_text(REACH)
    path = tmp_path / "sweep.toml"
    path.write_text('base = "reach.toml"\n' + text)
    return path


def test_a_sweep_step_longer_than_the_run_is_refused(tmp_path, capsys):
    path = _sweep(tmp_path, 'dt = 50.0\n[[axis]]\nfield = "wind.speed"\nvalues = [3.0, 5.0]\n')
    with pytest.raises(InputError) as info:
        load_sweep(path)
    assert (info.value.field, info.value.value) == ("dt", 50.0)
    assert info.value.expected == "a step <= t_final = 20.0 s"
    assert_refused(["sweep", str(path)], tmp_path / "out", [f"{path}: field 'dt' = 50.0"], capsys)
    path = _sweep(tmp_path, 'dt = 5.0\n[[axis]]\nfield = "t_final"\nvalues = [10.0, 2.0]\n')
    with pytest.raises(InputError) as info:
        load_sweep(path)
    assert (info.value.field, info.value.value) == ("t_final", 2.0) and "dt = 5.0 s" in info.value.expected
    path = _sweep(tmp_path, 'dt = 1e-9\n[[axis]]\nfield = "wind.speed"\nvalues = [3.0]\n')
    with pytest.raises(InputError) as info:
        load_sweep(path)
    assert info.value.field == "dt" and "max_steps = 1000000" in info.value.expected
    assert load_sweep(_sweep(tmp_path, 'dt = 0.05\n[[axis]]\nfield = "t_final"\nvalues = [10.0, 0.5]\n'))


@pytest.mark.parametrize(
    "axis, field, expected",
    [
        (f"start = 1.0\nstop = 2.0\nnum = {MAX_AXIS_VALUES + 1}", "axis[0].num", "at most 1000000 values"),
        ("low = 5.0\nhigh = 1.0\nnum = 3\nseed = 0", "axis[0].high", "a number >= low = 5.0"),
        ("low = -1e308\nhigh = 1e308\nnum = 3\nseed = 0", "axis[0].high", "a number within a float's range"),
        ("start = -1e308\nstop = 1e308\nnum = 3", "axis[0].stop", "a number within a float's range"),
        ("low = 0.0\nhigh = 1.0\nnum = 3\nseed = -1", "axis[0].seed", "an integer, from 0 to 2^64 - 1"),
    ],
)
def test_axes_that_cannot_be_made_are_refused(tmp_path, axis, field, expected):
    with pytest.raises(InputError) as info:
        load_sweep(_sweep(tmp_path, f'[[axis]]\nfield = "wind.direction"\n{axis}\n'))
    assert info.value.field == field and info.value.expected.startswith(expected), str(info.value)


def test_a_long_axis_is_checked_by_its_ends(tmp_path):
    """A fine axis loads at once: its smallest and largest numbers stand for the others, whose checks are
    intervals; a bad number among them is still found."""
    sweep = load_sweep(
        _sweep(tmp_path, '[[axis]]\nfield = "wind.speed"\nstart = 0.0\nstop = 9.0\nnum = 200000\n')
    )
    assert len(sweep) == 200000 and sweep.axes[0].values[-1] == 9.0
    with pytest.raises(InputError) as info:
        load_sweep(_sweep(tmp_path, '[[axis]]\nfield = "wind.speed"\nvalues = [1.0, 2.0, -0.5, 3.0]\n'))
    assert info.value.value == -0.5
    with pytest.raises(InputError) as info:
        load_sweep(_sweep(tmp_path, '[[axis]]\nfield = "wind.speed"\nvalues = [1.0, nan, 3.0]\n'))
    assert math.isnan(info.value.value)


NACA = (ROOT / "examples" / "naca0015.csv").read_text()


@pytest.mark.parametrize(
    "row, parts",
    [
        ("30,1e308,0.2", ["column 'cl' = 1e+308", "a lift coefficient of magnitude at most 1000"]),
        ("30,0.9,1e308", ["column 'cd' = 1e+308", "a drag coefficient >= 0, at most 1000"]),
        ("27.0000001,0.9,0.2", ["column 'alpha_deg' = 27.0000001", "by at least 0.001 deg"]),
    ],
)
def test_a_table_the_interpolation_cannot_hold_is_refused(tmp_path, capsys, row, parts):
    """Coefficients of 1e308 overflowed the cubics (an IndexError at load); angles 1e-7 deg apart would
    make the lookup's buckets by the billion."""
    lines = NACA.splitlines()
    number = next(i for i, line in enumerate(lines) if line.startswith("30,")) + 1
    (tmp_path / "table.csv").write_text(
        "\n".join(line if i + 1 != number else row for i, line in enumerate(lines)) + "\n"
    )
    (tmp_path / "boat.toml").write_text(
        'name = "t"\nbase = "default"\n[rudder]\nmodel = "table"\ntable = "table.csv"\n'
    )
    path = tmp_path / "reach.toml"
    path.write_text(REACH.replace('preset = "default"', 'file = "boat.toml"'))
    assert_refused(
        ["simulate", str(path)],
        tmp_path / "out",
        [f"{tmp_path / 'table.csv'}: line {number}", *parts],
        capsys,
    )


def test_a_stall_foil_of_huge_aspect_ratio_has_the_sections_slope():
    """``2 pi AR / (AR + 2)`` overflowed at ``AR = 1e308`` (a ZeroDivisionError in the run); the section's
    slope 2 pi is its limit, and the run is finite."""
    from sailsim.physics.coefficients.stall import lift_slope
    from sailsim.sim import simulate

    assert lift_slope(1e308) == 2 * math.pi and lift_slope(4.0) == pytest.approx(
        2 * math.pi * 4 / 6, rel=1e-15
    )
    sail = {"model": "stall", "c0": 0.05, "aspect_ratio": 1e308, "cl_max": 1.3, "cd_max": 1.18}
    result = simulate(
        {
            "t_final": 2.0,
            "boat": {"preset": "default", "sail": sail},
            "wind": {"speed": 5.0},
            "initial": {"psi": 1.57, "u": 1.0},
            "control": {"delta_s": -0.8},
            "solver": {"engine": "numpy"},
        }
    )
    assert result.success and all(math.isfinite(v) for v in result["u"])


# ---------------------------------------------------------------------------------------------- the campaign


def test_a_sample_of_the_campaign_finds_no_defect(tmp_path, capsys):
    """Two cases of each kind of mutation of beam_reach.toml (its runs cut to 2 s), in-process through
    ``sailsim.cli.main``, classified by the campaign's own rules: each a clean error, a stopped run with its
    rows, or an accepted run with finite numbers."""
    campaign = _campaign()
    base = {**campaign.base_files(2.0), **campaign.harness_files("default_boat.toml")}
    by_kind = defaultdict(list)
    for case in campaign.file_cases(2.0, {"beam_reach.toml"}):
        if len(by_kind[case.mutation]) < 2:
            by_kind[case.mutation].append(case)
    assert len(by_kind) >= 20  # numbers, strings, arrays, deletions, unknown keys, damaged syntax
    for k, case in enumerate(case for cases in by_kind.values() for case in cases):
        workdir = tmp_path / str(k)
        workdir.mkdir()
        campaign.write_case(case, base, workdir)
        status = main([case.command, str(workdir / case.target), "--out", str(workdir / "out")])
        kind, line = campaign.classify(status, capsys.readouterr().err, case.command, workdir / "out")
        assert kind in campaign.CLASSES, (case.name, kind, line)


def test_a_wind_shift_spread_beyond_a_half_turn_is_refused(tmp_path, capsys):
    """``wind.shift_std = 1e308`` ran past any timeout (the gusty wind's direction in the 1e308 rad):
    a standard deviation of direction beyond pi says nothing more than "from anywhere"."""
    text = (ROOT / "examples" / "gusty_course.toml").read_text()
    assert "shift_std = 0.2 " in text
    text = text.replace("shift_std = 0.2 ", "shift_std = 1e308 ", 1)
    path = tmp_path / "gusty.toml"
    path.write_text(text)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "field 'wind.shift_std' = 1e+308: expected an angle in [0, pi] (rad)" in err


def test_gravity_beyond_any_planets_is_refused_and_jupiters_runs(tmp_path, capsys):
    """``environment.g = 1e6`` (the 6-DOF heave then rings at kHz: minutes of steps, not stiff) is refused;
    Jupiter's 24.8 m/s^2 runs, the highest surface gravity of the solar system."""
    text = (ROOT / "examples" / "beam_reach.toml").read_text().replace("t_final = 100.0", "t_final = 2.0")
    text = text.replace('model = "3dof"', 'model = "6dof"')
    assert 'model = "6dof"' in text and "t_final = 2.0" in text
    for g, status in ((1e6, 2), (24.8, 0)):
        path = tmp_path / f"g{g:g}.toml"
        path.write_text(text + f"\n[environment]\ng = {g!r}\n")
        assert main(["simulate", str(path), "--out", str(tmp_path / f"out{g:g}")]) == status
    err = capsys.readouterr().err.strip()
    assert err == (f"sailsim: error: {tmp_path / 'g1e+06.toml'}: field 'environment.g' = 1000000.0: "
                   "expected a number in (0, 100] (m/s^2)")

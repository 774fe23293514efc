"""Partial boat files: ``base = "default"`` or ``base = "other.toml"`` takes a boat and overrides what the
file sets; the same in a scenario's [boat] table with ``preset`` or ``file`` and overriding sub-tables."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from sailsim import DEFAULT_BOAT, InputError, load_boat, load_scenario, scenario_from_dict
from sailsim.cli import main
from sailsim.cli import polar as polar_command
from sailsim.io import boat_to_toml, preset_table
from sailsim.params import Environment, SixDof
from sailsim.presets import complete_six_dof

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BIGGER_SAIL = 'name = "bigger sail"\nbase = "default"\n[sail]\narea = 0.767\n'


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def one_line_error(call, *args) -> InputError:
    with pytest.raises(InputError) as info:
        call(*args)
    assert "\n" not in str(info.value)
    return info.value


def bigger_sail_full_file() -> str:
    """The default boat written out in full, its sail area and name changed."""
    text = boat_to_toml(DEFAULT_BOAT)
    assert text.count("area = 0.59  #") == 1
    return text.replace("area = 0.59  #", "area = 0.767  #").replace(
        'name = "default"', 'name = "bigger sail"'
    )


def test_based_boat_gives_the_polar_of_the_full_file_with_that_number_changed(tmp_path, monkeypatch):
    based = write(tmp_path, "based.toml", BIGGER_SAIL)
    full = write(tmp_path, "full.toml", bigger_sail_full_file())
    assert load_boat(based) == load_boat(full)
    assert load_boat(based).sail == dataclasses.replace(DEFAULT_BOAT.sail, area=0.767)
    # the steady-state polar: both methods take the boat that `--boat` reads, and this one needs no runs
    # the figure is not compared (tests/test_polar_methods.py checks the command writes it): 3 savefigs less
    monkeypatch.setattr(polar_command, "plot_polar", lambda polar, path, *args, **kwargs: path)
    grid = ["--method", "equilibrium", "--tws", "5", "--twa-step-deg", "45", "--sail-step-deg", "30"]
    for name in ("based", "full", "default"):
        boat = [] if name == "default" else ["--boat", str(tmp_path / f"{name}.toml")]
        assert main(["polar", *grid, *boat, "--out", str(tmp_path / name)]) == 0
    polars = {name: (tmp_path / name / "polar.csv").read_text() for name in ("based", "full", "default")}
    assert polars["based"] == polars["full"]
    assert polars["based"] != polars["default"]  # the override is not lost


def test_a_base_file_is_relative_to_the_file_and_may_have_a_base(tmp_path):
    write(
        tmp_path,
        "boats/light.toml",
        'name = "light"\nbase = "default"\n[hull]\nm = 12.0\n[limits]\ndelta_r_max = 0.5\n',
    )
    top = write(
        tmp_path, "top.toml", 'base = "boats/light.toml"\n[hull]\nm11 = 14.0\n[six_dof]\nm33 = 40.0\n'
    )
    boat = load_boat(top)
    assert boat.name == "light"  # not set here: from the base
    assert (boat.hull.m, boat.hull.m11, boat.hull.m22) == (12.0, 14.0, DEFAULT_BOAT.hull.m22)
    assert boat.limits == dataclasses.replace(DEFAULT_BOAT.limits, delta_r_max=0.5)
    assert boat.six_dof == dataclasses.replace(DEFAULT_BOAT.six_dof, m33=40.0)
    assert boat.keel == DEFAULT_BOAT.keel


def test_a_base_without_six_dof_values_leaves_them_derived(tmp_path):
    partial = dataclasses.replace(DEFAULT_BOAT, six_dof=SixDof(J22=3.0))
    write(tmp_path, "partial.toml", boat_to_toml(partial))
    boat = load_boat(write(tmp_path, "top.toml", 'base = "partial.toml"\n[hull]\nm22 = 30.0\n'))
    assert boat.six_dof.J22 == 3.0 and boat.six_dof.m33 == 30.0  # m33 derived from the overridden m22


def test_a_cycle_of_base_files_is_one_line_naming_the_file_and_field(tmp_path):
    a = write(tmp_path, "a.toml", 'base = "b.toml"\n')
    b = write(tmp_path, "b.toml", 'base = "a.toml"\n')
    err = one_line_error(load_boat, a)
    assert (err.file, err.field, err.value) == (str(b), "base", "a.toml")
    assert "cycle" in str(err) and str(a.resolve()) in str(err)
    itself = write(tmp_path, "self.toml", 'base = "self.toml"\n')
    assert "cycle" in str(one_line_error(load_boat, itself))
    # a scenario whose boat file is in a cycle says so too
    scenario = write(tmp_path, "scenario.toml", '[boat]\nfile = "a.toml"\n')
    assert "cycle" in str(one_line_error(load_scenario, scenario))


@pytest.mark.parametrize(
    "base, words",
    [
        (
            '"yacht.toml"',
            ["field 'base' = 'yacht.toml'", "a preset ('default') or the path of an existing boat file"],
        ),
        ("3", ["field 'base' = 3", "a preset"]),
    ],
)
def test_a_bad_base_names_the_file_and_field(tmp_path, base, words):
    path = write(tmp_path, "boat.toml", f"base = {base}\n")
    err = one_line_error(load_boat, path)
    assert err.file == str(path)
    for word in words:
        assert word in str(err)


def test_errors_name_the_file_that_holds_the_bad_value(tmp_path):
    base = write(tmp_path, "base.toml", boat_to_toml(DEFAULT_BOAT).replace("m = 15.3", "m = -1.0"))
    top = write(tmp_path, "top.toml", 'base = "base.toml"\n[sail]\narea = 0.7\n')
    err = one_line_error(load_boat, top)
    assert (err.file, err.field, err.value) == (str(base), "hull.m", -1.0)
    top.write_text('base = "default"\n[sail]\narea = -0.7\n')
    err = one_line_error(load_boat, top)
    assert (err.file, err.field) == (str(top), "sail.area") and "> 0 (m^2)" in str(err)
    top.write_text('base = "default"\n[sail]\nareas = 0.7\n')
    assert "unknown key 'sail.areas'" in str(one_line_error(load_boat, top))
    # a base file without a base must be a whole boat: the missing field is its own
    write(tmp_path, "half.toml", 'name = "half"\n[sail]\narea = 0.7\n')
    top.write_text('base = "half.toml"\n')
    err = one_line_error(load_boat, top)
    assert (err.file, err.field) == (str(tmp_path / "half.toml"), "sail.r")  # c0, c1: by the foil model


def test_scenario_boat_preset_with_overriding_tables():
    s = scenario_from_dict({"boat": {"preset": "default", "name": "reefed", "sail": {"area": 0.4},
                                     "six_dof": {"m33": 50.0}}})
    assert s.boat.name == "reefed" and s.boat.sail == dataclasses.replace(DEFAULT_BOAT.sail, area=0.4)
    assert s.boat.six_dof == dataclasses.replace(DEFAULT_BOAT.six_dof, m33=50.0)
    assert s.boat.hull == DEFAULT_BOAT.hull
    err = one_line_error(scenario_from_dict, {"boat": {"preset": "default", "sail": {"area": "big"}}})
    assert (err.field, err.value) == ("boat.sail.area", "big")
    err = one_line_error(scenario_from_dict, {"boat": {"preset": "default", "base": "default"}})
    assert "unknown key 'boat.base'" in str(err) and "preset" in str(err)


def test_scenario_boat_file_with_overriding_tables(tmp_path):
    write(tmp_path, "boats/big.toml", BIGGER_SAIL)
    path = write(tmp_path, "scenario.toml", '[boat]\nfile = "boats/big.toml"\n[boat.hull]\nm = 16.0\n')
    boat = load_scenario(path).boat
    assert (boat.name, boat.sail.area, boat.hull.m) == ("bigger sail", 0.767, 16.0)
    # a boat file is never taken for a preset's name
    err = one_line_error(scenario_from_dict, {"boat": {"file": "default"}}, "s.toml", tmp_path)
    assert err.field == "boat.file" and "a preset" not in str(err)


def test_preset_table_reads_back_as_the_preset():
    assert scenario_from_dict({"boat": preset_table("default")}).boat == DEFAULT_BOAT


def test_example_boat_file_leaves_the_six_dof_values_derived():
    boat = load_boat(EXAMPLES / "default_boat.toml")
    assert dataclasses.replace(boat, six_dof=DEFAULT_BOAT.six_dof) == DEFAULT_BOAT
    assert boat == complete_six_dof(dataclasses.replace(DEFAULT_BOAT, six_dof=SixDof()), Environment())
    assert "[six_dof]" not in [
        line.strip() for line in (EXAMPLES / "default_boat.toml").read_text().splitlines()
    ]
    assert math.isclose(boat.six_dof.m33, DEFAULT_BOAT.hull.m22)


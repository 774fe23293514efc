"""Every numeric boat field sweeps: varied across a batch of heading-mode, optimal-sail scenarios it runs,
and each boat equals its scenario run alone (issue 16: a per-boat sail area did not pair with the sail
rule's 4 candidates; with 3 boats that crashed, with 4 the shapes broadcast and paired them wrongly)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sailsim.control.sail import optimal_sail_angle
from sailsim.io import load_boat, load_scenario
from sailsim.io_foils import read_table
from sailsim.params import Boat
from sailsim.presets import DEFAULT_BOAT
from sailsim.sim import simulate_scenarios

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FACTORS = (0.9, 1.0, 1.2)


def _base():
    """The Fig. 4 case on the 6-DOF model (every field in use), cut to 1 s after a step, optimal sail, the
    controller sampled at 10 Hz: the sail rule and the rudder allocation read every foil field at each
    sample, the derivative every field at each stage (continuous, a stall or table boat's per-boat sail
    trim is searched at every stage: three times the time for the same code)."""
    scenario = load_scenario(EXAMPLES / "step_response.toml")
    assert scenario.control.mode == "heading" and scenario.control.sail == "optimal"
    control = dataclasses.replace(scenario.control, sampling=10.0)
    return dataclasses.replace(scenario, model="6dof", t_final=1.0, initial={**scenario.initial, "psi": 0.5},
                               control=control)


def _numeric_fields(obj, prefix=""):
    """Dotted names of the numeric fields of ``obj`` (nested dataclasses walked, None left out)."""
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name)
        if dataclasses.is_dataclass(value):
            yield from _numeric_fields(value, f"{prefix}{field.name}.")
        elif isinstance(value, float) or (isinstance(value, tuple) and value and isinstance(value[0], float)):
            yield prefix + field.name


def _replaced(obj, dotted: str, value):
    head, _, rest = dotted.partition(".")
    if rest:
        return dataclasses.replace(obj, **{head: _replaced(getattr(obj, head), rest, value)})
    return dataclasses.replace(obj, **{head: value})


def _value(obj, dotted: str):
    for name in dotted.split("."):
        obj = getattr(obj, name)
    return obj


def _scaled(value, factor: float):
    return tuple(factor * v for v in value) if isinstance(value, tuple) else factor * value


def _table_boat(boat: Boat) -> Boat:
    alpha, cl, cd = read_table(EXAMPLES / "naca0015.csv")
    table = {
        "model": "table",
        "c0": None,
        "c1": None,
        "aspect_ratio": None,
        "cl_max": None,
        "cd_max": None,
        "oswald": None,
        "table_alpha": tuple(alpha),
        "table_cl": tuple(cl),
        "table_cd": tuple(cd),
    }
    return dataclasses.replace(
        boat, sail=dataclasses.replace(boat.sail, **table), rudder=dataclasses.replace(boat.rudder, **table)
    )


def _cases():
    paper = _base().boat
    stall = load_boat(EXAMPLES / "stall_boat.toml")
    stall = dataclasses.replace(stall, sail=dataclasses.replace(stall.sail, oswald=0.8))  # 1.2 x 0.8 <= 1
    cases = [("paper", paper, name) for name in _numeric_fields(paper)]
    cases += [
        ("stall", stall, f"{foil}.{name}")
        for foil in ("sail", "rudder", "keel")
        for name in ("c0", "aspect_ratio", "cl_max", "cd_max") + (("oswald",) if foil == "sail" else ())
    ]
    cases += [
        ("table", _table_boat(paper), f"{foil}.{name}")
        for foil in ("sail", "rudder")
        for name in ("table_cl", "table_cd")
    ]
    return cases


CASES = _cases()


def _leaves(obj, prefix=""):
    """Dotted names of every field of ``obj`` that is not a dataclass, a string or None."""
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(value, f"{prefix}{field.name}.")
        elif value is not None and not isinstance(value, str):
            yield prefix + field.name


def test_the_sweep_covers_every_numeric_field_of_the_default_boat():
    names = {name for kind, _, name in CASES if kind == "paper"}
    assert names == set(_leaves(_base().boat))
    assert {"sail.area", "sail.c1", "rudder.c1", "keel.area", "hull.m", "hull.resistance_linear",
            "limits.delta_s_max", "six_dof.m33"} <= names


@pytest.fixture(scope="module")
def run_alone():
    """``simulate_scenarios([scenario], dt=0.05)``, remembered for the scenario of each kind's boat as it is
    (a factor of 1.0): that run is the same for every field of the kind, so it runs once per kind."""
    unchanged = {}

    def run(kind, scenario, factor):
        if factor != 1.0:
            return simulate_scenarios([scenario], dt=0.05)
        if kind not in unchanged:
            unchanged[kind] = scenario, simulate_scenarios([scenario], dt=0.05)
        known, result = unchanged[kind]
        assert known == scenario
        return result

    return run


@pytest.mark.parametrize(("kind", "boat", "name"), CASES, ids=[f"{k}:{n}" for k, _, n in CASES])
def test_a_field_varied_across_a_batch_gives_each_boat_its_own_run(kind, boat, name, run_alone):
    base = dataclasses.replace(_base(), boat=boat)
    scenarios = [
        dataclasses.replace(base, boat=_replaced(boat, name, _scaled(_value(boat, name), f))) for f in FACTORS
    ]
    together = simulate_scenarios(scenarios, dt=0.05)
    assert together.success.all()
    for k, (factor, scenario) in enumerate(zip(FACTORS, scenarios)):
        alone = run_alone(kind, scenario, factor)
        np.testing.assert_allclose(
            together.final[k], alone.final[0], rtol=1e-7, atol=1e-8, err_msg=f"boat {k}"
        )
        assert together.final_delta_s[k] == pytest.approx(alone.final_delta_s[0], rel=1e-7, abs=1e-8)
    spread = np.ptp(together.final, axis=0)
    assert math.isfinite(spread.max())


def test_per_boat_sail_fields_pair_with_their_own_candidates_with_four_boats():
    """Dead downwind the rule's two maxima +-pi/2 tie and it keeps the first (+pi/2): if boat k's area
    scaled candidate k instead of its own four, the larger areas of the later candidates would win."""
    sail = dataclasses.replace(
        DEFAULT_BOAT.sail, area=np.array([0.5, 0.6, 0.7, 0.8]), c1=np.array([0.9, 1.0, 1.1, 1.2])
    )
    v_as = np.tile([-3.0, 0.0, 0.0], (4, 1))
    together = optimal_sail_angle(v_as, sail, np.full(4, 1.225), math.pi / 2)
    alone = [
        optimal_sail_angle(
            v_as[k], dataclasses.replace(sail, area=sail.area[k], c1=sail.c1[k]), 1.225, math.pi / 2
        )
        for k in range(4)
    ]
    np.testing.assert_array_equal(together, alone)
    assert np.all(together == math.pi / 2)

"""Physics at the edges: over a million random states (zero speed, head to wind, large angles, gales, every
model, every foil model) through every right-hand side give finite values (issue 16, class 7).

Hypothesis draws what is hard to hit by chance, per batch: a seed, the wind (calm to 60 m/s, from any
side), the current, the held angles (anywhere in their travel) and a handful of special states (all zero,
head to wind, heeled to the capsize limit, pitched near the Euler angles' singularity at 90 degrees); the
rest of each batch of 2,000 states comes from the seed.  The 6-DOF kinematics (Fossen's Euler angles)
divide by ``cos(theta)``: pitch is drawn within 89.4 degrees, where a sailboat never goes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sailsim.control import scenario_controller
from sailsim.io import load_boat, scenario_from_dict
from sailsim.models import MODELS, Inputs
from sailsim.params import Environment
from sailsim.physics.frames import wind_velocity
from sailsim.presets import DEFAULT_BOAT, complete_six_dof
from sailsim.sim.core import Loop

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BATCH = 2000
EXAMPLES_PER_CASE = 60  # 60 batches of 2,000 states = 120,000 per model and boat: 1.08e6 in all
ENVIRONMENT = Environment()
BOATS = {"paper foils": DEFAULT_BOAT, "stall and table foils": load_boat(EXAMPLES / "stall_boat.toml")}
PITCH_LIMIT = math.radians(89.4)

finite_floats = st.floats(allow_nan=False, allow_infinity=False)
conditions = st.fixed_dictionaries({
    "seed": st.integers(0, 2**32 - 1),
    "wind_speed": st.one_of(st.just(0.0), st.floats(0.0, 60.0)),
    "wind_from": st.floats(-math.pi, math.pi),
    "current": st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    "sail": st.floats(-1.0, 1.0),  # of the travel
    "rudder": st.floats(-1.0, 1.0),
})


def random_states(model: str, boat, condition: dict) -> np.ndarray:
    """``BATCH`` states of ``model``: broad random ones, then the special rows."""
    names = MODELS[model].state_names
    rng = np.random.default_rng(condition["seed"])
    spread = {"x": 1e5, "y": 1e5, "z": 0.5, "psi": 4 * math.pi, "phi": boat.limits.capsize_heel,
              "theta": PITCH_LIMIT, "u": 15.0, "v": 8.0, "w": 3.0, "p": 4.0, "q": 4.0, "r": 4.0}
    states = np.stack([rng.uniform(-spread[name], spread[name], BATCH) for name in names], axis=1)
    special = np.zeros((6, len(names)))
    index = {name: k for k, name in enumerate(names)}
    special[1, index["psi"]] = condition["wind_from"]  # head to wind, at rest
    special[2, [index["psi"], index["u"]]] = condition["wind_from"], 1e-12  # head to wind, barely moving
    special[3, index["r"]] = 4.0  # spinning at rest
    if "phi" in index:
        special[4, index["phi"]] = boat.limits.capsize_heel  # on its side
    if "theta" in index:
        special[5, index["theta"]] = PITCH_LIMIT
    states[: len(special)] = special
    return states


def held_angles(boat, condition: dict) -> Inputs:
    return Inputs(condition["sail"] * boat.limits.delta_s_max, condition["rudder"] * boat.limits.delta_r_max)


def flows(condition: dict):
    wind = np.asarray(wind_velocity(condition["wind_speed"], condition["wind_from"]), dtype=float)
    return wind, np.array([*condition["current"], 0.0])


@pytest.mark.parametrize("boat_name", BOATS)
@pytest.mark.parametrize("model", MODELS)
@settings(max_examples=EXAMPLES_PER_CASE, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(condition=conditions)
def test_every_right_hand_side_is_finite_at_any_state(model, boat_name, condition):
    boat = complete_six_dof(BOATS[boat_name], ENVIRONMENT)
    states = random_states(model, boat, condition)
    wind, current = flows(condition)
    for exact in (True, False):
        if not exact and boat_name != "paper foils":
            continue  # the simplified force (12)-(13) holds for model (11) only
        state_dot = MODELS[model].rhs(states, held_angles(boat, condition), boat, ENVIRONMENT, wind, current,
                                      exact)
        assert state_dot.shape == states.shape
        bad = ~np.all(np.isfinite(state_dot), axis=1)
        assert not bad.any(), f"non-finite derivative at {states[bad][0]} ({condition})"


@pytest.mark.parametrize("model", MODELS)
@settings(max_examples=20, deadline=None)
@given(condition=conditions, gains=st.tuples(*(st.floats(1e-3, 1e3),) * 3, st.floats(0.0, 1e3)))
def test_the_closed_loop_is_finite_at_any_state_with_any_gains(model, condition, gains):
    """The backstepping controller (19)-(22) with the optimal sail rule, integrated with the plant: its
    rudder allocation ``asin(sat(.))`` divides by the speed through water, which is zero at rest."""
    scenario = scenario_from_dict({
        "boat": {"preset": "default"}, "model": model,
        "control": {"mode": "heading", **dict(zip(("k1", "k2", "k3", "k4"), gains)),
                    "reference": {"times": [0.0], "headings": [1.0]}},
    })
    boat = complete_six_dof(scenario.boat, ENVIRONMENT)
    wind, current = flows(condition)
    controller = scenario_controller(scenario.control, None, boat, ENVIRONMENT)
    loop = Loop(scenario.model, boat, ENVIRONMENT, wind, current, controller)
    plant = random_states(model, boat, condition)[:200]
    y, hold = loop.start(plant)
    y_dot = loop.derivative(0.0, y, hold)
    assert np.all(np.isfinite(y_dot)) and np.all(np.isfinite(hold.command.delta_r))

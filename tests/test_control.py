"""Section 4: the heading controller (19)-(22), the rudder allocation, the sail rule, references, closed
loop."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import assert_one_line_input_error
from sailsim.control import HeadingCommand, Observation
from sailsim.control.heading import SPEED_FLOOR, backstepping, heading_commands, lyapunov, rudder_allocation
from sailsim.control.reference import heading_reference, reference_breakpoints
from sailsim.control.sail import optimal_sail_angle
from sailsim.io import load_scenario, scenario_from_dict, scenario_to_toml
from sailsim.models import get_model
from sailsim.physics.foils import foil_force, rudder_load
from sailsim.physics.frames import wind_velocity
from sailsim.presets import DEFAULT_BOAT
from sailsim.scenario import HeadingReference
from sailsim.sim import simulate
from sailsim.sim.sensors import observe

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RHO_AIR, RHO_WATER = 1.225, 1025.0

# ------------------------------------------------------------------------------------ Lyapunov (19)-(22)

gain = st.floats(0.2, 8.0)
case = st.tuples(gain, gain, gain, gain,  # k1..k4
                 st.floats(-math.pi, math.pi), st.floats(-2.0, 2.0),  # psi(0) - psi_r(0), omega_3(0)
                 st.floats(-2.0, 2.0), st.floats(-0.5, 0.5))  # c, psi_r_dot (a ramp)


def ideal_plant(cases, t_final=3.0, dt=2.5e-3):
    """RK4 of (19) ``psi_ddot = u + c`` with (21)-(22), constant ``c``, ramp ``psi_r = rate t``, for a batch.

    The state carries ``W``, the integral of the ``V_dot`` the paper derives.  Returns ``V``, ``c_hat``
    and ``W`` at every step, ``(n_steps + 1, N)``.
    """
    k1, k2, k3, k4, psi0, omega0, c, rate = np.array(cases, dtype=float).T

    def rates(t, y):
        psi, omega, c_hat, _ = y
        law = backstepping(psi, omega, c_hat, rate * t, rate, 0.0, k1, k2, k3, k4)
        claimed = -k1 * np.sin(psi - rate * t) ** 2 - k3 / k2 * (omega - law.omega_3d) ** 2
        return np.stack([omega, law.u + c, law.c_hat_dot, claimed])

    y, t = np.stack([psi0, omega0, 0 * c, 0 * c]), 0.0
    history = [y]
    for _ in range(round(t_final / dt)):
        a = rates(t, y)
        b = rates(t + dt / 2, y + dt / 2 * a)
        c_ = rates(t + dt / 2, y + dt / 2 * b)
        d = rates(t + dt, y + dt * c_)
        y, t = y + dt / 6 * (a + 2 * b + 2 * c_ + d), t + dt
        history.append(y)
    psi, omega, c_hat, W = np.moveaxis(np.array(history), 1, 0)
    times = dt * np.arange(len(history))[:, None]
    return lyapunov(psi, omega, c_hat, c, rate * times, rate, k1, k2, k4), c_hat, W


# the ideal plant runs its cases as one batch, at about the cost of one case (1,200 steps of NumPy calls): a
# few examples of many cases check more cases than many examples of a few
@settings(max_examples=3, deadline=None)
@given(st.lists(case, min_size=40, max_size=100))
def test_lyapunov_function_never_increases_on_the_ideal_plant(cases):
    V, _, W = ideal_plant(cases)
    assert np.all(np.diff(V, axis=0) <= 1e-10 * (1.0 + V[0]))
    # and it decreases at the rate the paper derives, V_dot = -k1 sin^2 - (k3/k2) (omega_3 - omega_3d)^2
    assert np.allclose(V - V[0], W, rtol=0.0, atol=1e-6 * (1.0 + V[0]))


def test_the_papers_printed_weight_k2_over_2k4_is_not_a_lyapunov_function():
    # with k2 != 1 the cross terms (omega_3 - omega_3d)(c - c_hat) of V_dot do not cancel
    k1, k2, k3, k4, c = 4.0, 0.5, 2.5, 0.2, 1.0
    V, c_hat, _ = ideal_plant([(k1, k2, k3, k4, 0.0, 0.0, c, 0.0)], t_final=1.0)
    printed = V + (k2 / (2 * k4) - 1 / (2 * k2 * k4)) * (c - c_hat) ** 2
    assert np.all(np.diff(V, axis=0) <= 0.0) and (printed - printed[0]).max() > 1e-3


# ------------------------------------------------------------------------------------ rudder allocation


def test_allocation_inverts_the_rudder_torque_of_13():
    # l_r = 0, no sway, no rotation, simplified force:
    # tau_r,3 = -lambda_r c1_r r_r |v|^2 sin(2 delta_r) exactly
    boat = dataclasses.replace(DEFAULT_BOAT, rudder=dataclasses.replace(DEFAULT_BOAT.rudder, l=0.0))
    speed = np.array([0.5, 1.0, 2.0, 2.0, 1.5])
    u = np.array([0.3, -1.0, 4.0, -6.0, 0.0])  # rad/s^2
    delta_r, saturated = rudder_allocation(u, speed, boat, RHO_WATER)
    assert not saturated.any()
    v = np.stack([speed, 0 * speed, 0 * speed], axis=-1)
    torque = rudder_load(boat.rudder, RHO_WATER, v, 0 * v, np.zeros(3), delta_r, 0.0, exact=False).torque.z
    assert np.allclose(torque, boat.hull.J33 * u, rtol=1e-12, atol=1e-12)
    # u > 0 asks to turn counter-clockwise (to port): trailing edge to port, delta_r < 0
    assert delta_r[0] < 0 < delta_r[1]


def test_allocation_saturates_and_stays_finite_at_zero_speed():
    limit = DEFAULT_BOAT.limits.delta_r_max
    delta_r, saturated = rudder_allocation(
        np.array([0.5, -0.5, 0.0, 1e-4]), np.zeros(4), DEFAULT_BOAT, RHO_WATER
    )
    assert np.all(np.isfinite(delta_r))
    assert list(saturated) == [True, True, False, False]
    assert delta_r[0] == -limit and delta_r[1] == limit and delta_r[2] == 0.0
    # below the floor the demand is computed at SPEED_FLOOR
    at_floor = rudder_allocation(1e-4, SPEED_FLOOR, DEFAULT_BOAT, RHO_WATER)[0]
    assert rudder_allocation(1e-4, 0.0, DEFAULT_BOAT, RHO_WATER)[0] == at_floor
    # the rudder limit (35 deg) comes before asin's pi/4: saturated although |sat_1 argument| < 1
    delta_r, saturated = rudder_allocation(2.2, 1.0, DEFAULT_BOAT, RHO_WATER)  # sat_1 argument 0.98
    assert saturated and delta_r == -limit


# ------------------------------------------------------------------------------------ sail rule (4.2)


def longitudinal_force(v_as, delta_s, exact):
    sail = DEFAULT_BOAT.sail
    normal = np.stack([-np.sin(delta_s), np.cos(delta_s), 0 * delta_s], axis=-1)
    return foil_force(0.5 * RHO_AIR * sail.area, sail.c0, sail.c1, v_as, normal, exact).x


def test_sail_rule_beats_every_angle_of_a_fine_grid(rng):
    # random apparent velocities v_as = v - v_w (with a vertical part, as when heeled) and sail limits;
    # F_s,1 of the simplified force (12) is what the rule maximizes.  The exact force of (1) with (11) only
    # adds -lambda_s c0 |v_as| v_as, independent of delta_s: same optimum, the rule is exact for it too.
    # Against the full sail kernel (apparent velocity at the centre of effort, with the yaw rate), along
    # the Fig. 4 run (|r| up to 0.65 rad/s) the optimum over a 0.1-degree grid lies within 0.17 degree of
    # the rule's angle and gives at most 2.3e-5 lambda_s |v_as|^2 more F_s,1.
    n = 300
    v_as = rng.normal(size=(n, 3)) * [4.0, 4.0, 0.5]
    limits = rng.choice([math.pi / 2, math.pi / 2, math.radians(30.0), math.radians(70.0), math.pi], size=n)
    rule = optimal_sail_angle(v_as, DEFAULT_BOAT.sail, RHO_AIR, limits)
    assert np.all(np.abs(rule) <= limits)
    for exact in (False, True):
        best = longitudinal_force(v_as, rule, exact)
        for limit in np.unique(limits):
            rows = limits == limit
            grid = np.radians(np.arange(-10 * math.degrees(limit), 10 * math.degrees(limit) + 0.5) / 10.0)
            forces = longitudinal_force(v_as[rows, None, :], grid, exact)
            scale = 0.5 * RHO_AIR * DEFAULT_BOAT.sail.area * (v_as[rows] ** 2).sum(axis=-1)
            assert np.all(best[rows] >= forces.max(axis=1) - 1e-12 * scale)
    # one by one as in a batch
    assert optimal_sail_angle(v_as[7], DEFAULT_BOAT.sail, RHO_AIR, limits[7]) == rule[7]


def test_sail_rule_cases():
    sail, limit = DEFAULT_BOAT.sail, math.pi / 2
    # head to wind (v_as along +x): sail along the boat; dead downwind: sail across (either side)
    assert optimal_sail_angle(np.array([6.0, 0.0, 0.0]), sail, RHO_AIR, limit) == 0.0
    assert abs(optimal_sail_angle(np.array([-4.0, 0.0, 0.0]), sail, RHO_AIR, limit)) == pytest.approx(
        math.pi / 2
    )
    # wind from port (v_as,2 > 0): boom to starboard, delta_s = beta / 2 > 0
    beta = math.atan2(3.0, 1.0)
    assert optimal_sail_angle(np.array([1.0, 3.0, 0.0]), sail, RHO_AIR, limit) == pytest.approx(beta / 2)
    # with a sail that turns all round, of the two equal maxima beta/2 and beta/2 - pi the smaller is kept
    assert optimal_sail_angle(np.array([1.0, 3.0, 0.0]), sail, RHO_AIR, math.pi) == pytest.approx(beta / 2)


# ------------------------------------------------------------------------------------ references


def test_reference_steps_and_ramp():
    steps = HeadingReference(times=(0.0, 50.0), headings=(1.5, 0.7))
    psi_r, rate, accel = heading_reference(steps, np.array([0.0, 49.9, 50.0, 80.0]))
    assert list(psi_r) == [1.5, 1.5, 0.7, 0.7] and not rate.any() and not accel.any()
    assert list(reference_breakpoints(steps, 100.0)) == [50.0]
    assert len(reference_breakpoints(steps, 40.0)) == 0
    ramp = HeadingReference(times=(5.0,), headings=(0.2,), rate=0.1, ramp_start=10.0)
    psi_r, rate, _ = heading_reference(ramp, np.array([0.0, 10.0, 30.0]))
    assert np.allclose(psi_r, [0.2, 0.2, 2.2]) and list(rate) == [0.0, 0.1, 0.1]
    assert list(reference_breakpoints(ramp, 100.0)) == [10.0]


# ------------------------------------------------------------------------------------ closed loop, Fig. 4

FIG4 = EXAMPLES / "step_response.toml"
BAND = 0.02  # settling band: 2 % of the step


def step_figures(result, t_step, t_end, old, new):
    """Settling time (s, 2 % band), largest overshoot (fraction of the step) and largest |error| after
    settling."""
    rows = (result.t >= t_step) & (result.t < t_end)
    t, error = result.t[rows], (result["psi"] - result["psi_ref"])[rows]
    step = new - old
    outside = np.nonzero(np.abs(error) > BAND * abs(step))[0]
    settle = t[outside[-1] + 1] - t_step if len(outside) else 0.0
    overshoot = max(0.0, float(np.max(error * np.sign(step)))) / abs(step)
    return settle, overshoot, float(np.max(np.abs(error[t >= t_step + settle])))


@pytest.fixture(scope="module")
def fig4():
    return load_scenario(FIG4)


def check_fig4(result, settle_max, overshoot_max):
    """Both steps settle within ``settle_max`` s (then stay in the 2 % band), overshooting less than
    given."""
    assert result.success and result.t[-1] == 100.0
    first = step_figures(result, 0.0, 50.0, 0.0, math.pi / 2)
    second = step_figures(result, 50.0, 100.01, math.pi / 2, math.pi / 4)
    for (settle, overshoot, after), step in zip((first, second), (math.pi / 2, math.pi / 4)):
        assert settle <= settle_max and overshoot <= overshoot_max and after <= BAND * step
    assert abs(result["psi"][-1] - math.pi / 4) < 3e-3
    return first, second


def test_fig4_step_response_settles_on_each_reference(fig4):
    # measured (3dof, continuous): step 1 (0 -> pi/2) settles in 30.3 s with 9.8 % overshoot; step 2
    # (pi/2 -> pi/4) in 17.6 s with 4.0 %; final |error| 1.2e-3 rad.  The slow tail is the integral
    # action: with the paper's gains the linearized loop has a real pole at about -0.07 1/s.
    assert (fig4.model, fig4.control.sail, fig4.control.sampling) == ("3dof", "optimal", "continuous")
    result = simulate(fig4)
    (settle1, over1, _), (settle2, over2, _) = check_fig4(result, settle_max=35.0, overshoot_max=0.12)
    assert settle2 < settle1 and 0.02 < over2 < over1
    assert set(result.names) >= {"psi_ref", "c_hat", "rudder_saturated"}
    # the rudder saturates while the boat bears away from head to wind and right after the second step
    saturated = result.t[result["rudder_saturated"] == 1.0]
    assert 0 < len(saturated) < 0.1 * len(result) and saturated.min() < 2.0 and (saturated > 50.0).any()
    # the sail rule keeps the boom to port (wind from starboard) and the boat sails: faster on the beam reach
    assert np.all(result["delta_s"][result.t > 2.0] < 0.0)
    speed = result["speed"]  # 1.66 m/s on the beam reach, 0.88 m/s close-hauled (45 degrees off the wind)
    assert speed[result.t == 49.0][0] > 1.5 and 0.8 < speed[-1] < 1.0


@pytest.mark.parametrize("change", [{"model": "4dof"}, {"model": "6dof"}, {"sampling": 10.0}],
                         ids=["4dof", "6dof", "sampled-10Hz"])
def test_same_controller_holds_headings(fig4, change):
    # measured: 4dof 30.2 s / 9.8 % then 16.0 s / 3.7 %; 6dof 21.8 s / 5.8 % then 2.8 s / 1.7 %;
    # sampled at 10 Hz (3dof) 30.4 s / 9.9 % then 18.0 s / 4.2 %
    if "model" in change:  # roll, heave, pitch start at rest (missing initial states are zero)
        scenario = dataclasses.replace(fig4, **change)
    else:
        scenario = dataclasses.replace(fig4, control=dataclasses.replace(fig4.control, **change))
    check_fig4(simulate(scenario), settle_max=35.0, overshoot_max=0.12)


def test_sampled_commands_are_held_between_samples(fig4):
    control = dataclasses.replace(fig4.control, sampling=10.0)
    result = simulate(dataclasses.replace(fig4, control=control, t_final=6.0, output_dt=0.05))
    # rows at k/10 + 0.05 repeat the row at k/10: the commands computed at a sample hold until the next
    for name in ("delta_s", "delta_r", "c_hat", "rudder_saturated"):
        assert np.array_equal(result[name][1::2], result[name][0:-1:2])
    assert len(np.unique(result["delta_s"])) == 60  # one value per sample (the rudder is saturated at first)


def test_heading_commands_batch_equal_one_by_one(fig4, rng):
    plants = rng.normal(size=(6, 6))
    c_hat = rng.normal(size=6)
    observation = observe(get_model("3dof"), plants, 60.0, wind_velocity(5.0, 0.0), np.zeros(3))
    target = HeadingCommand(*heading_reference(fig4.control.reference, 60.0))
    args = (fig4.control, fig4.boat, fig4.environment)
    batch = heading_commands(*args, observation, target, c_hat)
    for k in range(6):
        one = heading_commands(*args, Observation(*(f[k:k + 1] for f in observation)), target, c_hat[k:k + 1])
        assert all(np.isclose(a[0], b[k], rtol=1e-14, atol=0) for a, b in zip(one, batch))


# ------------------------------------------------------------------------------------ files

HEADING = """[boat]
preset = "default"
[control]
mode = "heading"
{control}
[control.reference]
{reference}
"""
REFERENCE = "times = [0.0, 50.0]\nheadings = [1.0, 0.5]"


def test_round_trip_of_heading_control():
    text = HEADING.format(
        control="k4 = 0.0\nsail = -0.6\nsampling = 20",
        reference="times = [0.0, 30.0]\nheadings = [1.0, 0.5]\nrate = 0.01\nramp_start = 40.0",
    )
    scenario = scenario_from_dict(tomllib.loads(text))
    assert scenario.control.sail == -0.6 and scenario.control.sampling == 20.0 and scenario.control.k1 == 4.0
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(scenario))) == scenario
    fig4 = load_scenario(FIG4)
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(fig4))) == fig4


BAD_CONTROL = {
    "negative gain": ("k2 = -1.4", REFERENCE, ["field 'control.k2' = -1.4", "> 0 (1/s^2)"]),
    "unsorted times": (
        "",
        "times = [50.0, 0.0]\nheadings = [1.0, 0.5]",
        ["field 'control.reference.times' = [50.0, 0.0]", "strictly increasing", "(s)"],
    ),
    "times and headings": (
        "",
        "times = [0.0, 50.0]\nheadings = [1.0]",
        ["field 'control.reference.headings' = [1.0]", "2 headings", "(rad)"],
    ),
    "no reference times": ("", "times = []\nheadings = []", ["control.reference.times", "non-empty"]),
    "zero sampling": (
        "sampling = 0.0",
        REFERENCE,
        ["field 'control.sampling' = 0.0", "'continuous' or", "> 0 (Hz)"],
    ),
    "negative sampling": ("sampling = -10", REFERENCE, ["field 'control.sampling' = -10", "(Hz)"]),
    "unknown sampling": ('sampling = "discrete"', REFERENCE, ["'discrete'", "'continuous' or"]),
    "unknown sail": (
        'sail = "best"',
        REFERENCE,
        ["field 'control.sail' = 'best'", "'optimal' or a finite number (rad)"],
    ),
    "negative time": ("", "times = [-1.0]\nheadings = [1.0]", ["control.reference.times[0]", ">= 0 (s)"]),
    "missing reference": ("", None, ["field 'control.reference' = missing", "[control.reference]"]),
}


@pytest.mark.parametrize("control, reference, parts", BAD_CONTROL.values(), ids=BAD_CONTROL.keys())
def test_bad_controller_input_is_one_line_naming_the_field_and_exits_2(
    tmp_path, capsys, control, reference, parts
):
    text = HEADING.format(control=control, reference=reference)
    if reference is None:
        text = text[:text.index("[control.reference]")]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert_one_line_input_error(path, parts, tmp_path, capsys)

"""The 3/4/6-DOF models against analytic cases, invariants and each other."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import with_hull
from sailsim.models import MODELS, Inputs
from sailsim.params import Current, Wind
from sailsim.physics import component_loads
from sailsim.physics.frames import dot, to_body
from sailsim.physics.hull import restoring
from sailsim.presets import DEFAULT_BOAT, complete_six_dof
from sailsim.scenario import OpenLoop, Scenario, Solver
from sailsim.sim import simulate

TIGHT = Solver(method="DOP853", max_step=0.5, rtol=1e-10, atol=1e-12)
STILL = np.zeros(3)


def run(model, boat=DEFAULT_BOAT, *, t_final=60.0, wind=Wind(5.0, 0.3), current=Current(), initial=None,
        delta_s=-0.6, delta_r=0.1, solver=TIGHT, output_dt=0.5):
    scenario = Scenario(
        boat=boat,
        model=model,
        t_final=t_final,
        output_dt=output_dt,
        wind=wind,
        current=current,
        initial=initial if initial is not None else {"psi": 1.2, "u": 0.8, "v": 0.1, "r": 0.05},
        control=OpenLoop(delta_s=delta_s, delta_r=delta_r),
        solver=solver,
    )
    result = simulate(scenario)
    assert result.success, result.message
    return result


def frictionless_foils(boat):
    """``boat`` whose foils have no zero-incidence drag and whose hull has only linear resistance."""
    return dataclasses.replace(
        with_hull(boat, resistance_quadratic=(0.0, 0.0, 0.0), rotational_quadratic=(0.0, 0.0, 0.0)),
        sail=dataclasses.replace(boat.sail, c0=0.0), rudder=dataclasses.replace(boat.rudder, c0=0.0),
        keel=dataclasses.replace(boat.keel, c0=0.0))


@pytest.mark.parametrize("model", ["3dof", "4dof", "6dof"])
def test_pure_surge_decays_exponentially_with_time_constant_m11_over_c2(model):
    boat = frictionless_foils(DEFAULT_BOAT)
    result = run(model, boat, wind=Wind(0.0, 0.0), initial={"u": 1.5}, delta_s=0.0, delta_r=0.0, t_final=40.0)
    tau = boat.hull.m11 / boat.hull.resistance_linear[0]
    assert np.allclose(result["u"], 1.5 * np.exp(-result.t / tau), rtol=1e-7, atol=1e-9)
    assert np.allclose(result["x"], 1.5 * tau * (1 - np.exp(-result.t / tau)), rtol=1e-7, atol=1e-8)
    assert np.allclose(result["v"], 0.0, atol=1e-12) and np.allclose(result["r"], 0.0, atol=1e-12)


def _random_states(model, rng, count):
    names = MODELS[model].state_names
    scale = {"x": 10, "y": 10, "psi": 3, "u": 1.5, "v": 0.4, "r": 0.5, "phi": 0.3, "p": 0.5,
             "z": 0.02, "theta": 0.1, "w": 0.1, "q": 0.3}
    return rng.uniform(-1, 1, (count, len(names))) * np.array([scale[n] for n in names])


def _kinetic_power(model, boat, state, state_dot):
    """``dT/dt`` with ``T = 1/2 v.M v + 1/2 omega.J omega`` (the body-frame kinetic energy of (14), (9))."""
    kin = MODELS[model].kinematics(state)
    h, s = boat.hull, boat.six_dof
    if model == "3dof":
        u, v, r = state[:, 3], state[:, 4], state[:, 5]
        return h.m11 * u * state_dot[:, 3] + h.m22 * v * state_dot[:, 4] + h.J33 * r * state_dot[:, 5], kin
    v_dot, omega_dot = state_dot[:, [3, 4, 9]], state_dot[:, [10, 11, 5]]
    return (np.sum(kin.v.array() * np.array([h.m11, h.m22, s.m33]) * v_dot, axis=-1)
            + np.sum(kin.omega.array() * np.array([h.J11, s.J22, h.J33]) * omega_dot, axis=-1)), kin


def _power_at_random_states(model, boat, env, rng):
    """300 random states in a wind, held angles: the states, dT/dt by the model, kinematics and loads."""
    states = _random_states(model, rng, 300)
    wind = np.asarray([3.0, -1.0, 0.0])
    state_dot = MODELS[model].rhs(states, Inputs(0.4, -0.2), boat, env, wind, STILL)
    power, kin = _kinetic_power(model, boat, states, state_dot)
    loads = component_loads(boat, env, kin.v, kin.omega, to_body(kin.R, wind), 0 * kin.v, 0.4, -0.2)
    return states, power, kin, loads


def test_3dof_kinetic_energy_balance_has_the_papers_extra_term(rng, env):
    """(17)-(18): dT/dt = work of the loads + (m22 - m11) r u v, the Munk moment's work that (14) omits."""
    boat = DEFAULT_BOAT
    states, power, kin, loads = _power_at_random_states("3dof", boat, env, rng)
    work = dot(loads.force, kin.v) + dot(loads.torque, kin.omega)
    u, v, r = states[:, 3], states[:, 4], states[:, 5]
    assert np.allclose(power, work + (boat.hull.m22 - boat.hull.m11) * r * u * v, rtol=1e-10, atol=1e-10)


def test_6dof_inertial_terms_do_no_work(rng, env):
    """(9): C_T(nu) is skew, so dT/dt is exactly the work of the loads, restoring and damping."""
    boat = DEFAULT_BOAT
    states, power, kin, loads = _power_at_random_states("6dof", boat, env, rng)
    s, z, phi, theta = boat.six_dof, states[:, 6], states[:, 7], states[:, 8]
    buoyancy = env.rho_water * env.g * (s.displaced_volume - s.waterplane_area * z)
    f_res, t_res = restoring(
        kin.R, boat.hull.m * env.g, buoyancy, boat.hull.l_phi, s.gm_longitudinal, phi, theta
    )
    work = (
        dot(loads.force + f_res, kin.v)
        + dot(loads.torque + t_res, kin.omega)
        - s.heave_damping * kin.v.z ** 2
        - s.pitch_damping * kin.omega.y ** 2
    )
    assert np.allclose(power, work, rtol=1e-10, atol=1e-10)


def test_no_energy_gain_without_wind_or_current():
    """With m11 = m22 (where (17)-(18) equal (9)), the kinetic energy never grows in still air and water."""
    boat = with_hull(DEFAULT_BOAT, m22=DEFAULT_BOAT.hull.m11)
    result = run(
        "3dof", boat, wind=Wind(0.0, 0.0), initial={"u": 1.5, "v": 0.4, "r": 0.8}, delta_s=0.5, delta_r=-0.3
    )
    h = boat.hull
    energy = 0.5 * (h.m11 * result["u"] ** 2 + h.m22 * result["v"] ** 2 + h.J33 * result["r"] ** 2)
    assert np.all(np.diff(energy) <= 1e-12) and energy[-1] < 0.2 * energy[0]


MIRROR = {"y": -1, "psi": -1, "v": -1, "r": -1, "phi": -1, "p": -1, "delta_s": -1, "delta_r": -1,
          "leeway": -1, "awa": -1, "twa": -1, "twd": -1}


@pytest.mark.parametrize("model", ["3dof", "4dof", "6dof"])
def test_wind_from_the_other_side_gives_the_mirrored_trajectory(model):
    initial = {"psi": 1.2, "u": 0.8, "v": 0.1, "r": 0.05} | ({} if model == "3dof" else {"phi": 0.02})
    mirrored_initial = {k: MIRROR.get(k, 1) * v for k, v in initial.items()}
    a = run(
        model, wind=Wind(5.0, 0.3), current=Current((0.2, 0.1)), initial=initial, delta_s=-0.6, delta_r=0.1
    )
    b = run(
        model,
        wind=Wind(5.0, -0.3),
        current=Current((0.2, -0.1)),
        initial=mirrored_initial,
        delta_s=0.6,
        delta_r=-0.1,
    )
    assert abs(a["psi"][-1] - a["psi"][0]) > 0.02  # the case does turn
    for name in a.names:
        assert np.allclose(b[name], MIRROR.get(name, 1) * a[name], rtol=1e-6, atol=1e-7), name


def test_6dof_with_heave_roll_pitch_held_is_the_3dof_model(rng, env):
    """Equal derivatives wherever m11 = m22; otherwise they differ by exactly the Munk moment in yaw."""
    wind = np.asarray([-4.0, 1.0, 0.0])
    current = np.asarray([0.1, -0.2, 0.0])
    planar = _random_states("3dof", rng, 200)
    full = np.zeros((200, 12))
    full[:, :6] = planar
    inputs = Inputs(rng.uniform(-1.5, 1.5, 200), rng.uniform(-0.6, 0.6, 200))
    d3 = MODELS["3dof"].rhs(planar, inputs, DEFAULT_BOAT, env, wind, current)
    d6 = MODELS["6dof"].rhs(full, inputs, DEFAULT_BOAT, env, wind, current)
    h = DEFAULT_BOAT.hull
    munk = -(h.m22 - h.m11) * planar[:, 3] * planar[:, 4] / h.J33
    assert np.allclose(d6[:, :5], d3[:, :5], rtol=1e-12, atol=1e-12)
    assert np.allclose(d6[:, 5], d3[:, 5] + munk, rtol=1e-12, atol=1e-12)

    boat = with_hull(DEFAULT_BOAT, m22=h.m11)
    boat = dataclasses.replace(boat, six_dof=dataclasses.replace(boat.six_dof, m33=h.m11))

    def held(t, y):
        dy = MODELS["6dof"].rhs(y, Inputs(-0.6, 0.1), boat, env, wind, current)
        dy[6:] = 0.0
        return dy

    y0 = np.zeros(12)
    y0[2:5] = (1.2, 0.8, 0.1)
    # over 20 s (60 s before): the boat turns by 0.84 rad, and the runs agree to 1e-11 (3e-8 over 60 s)
    six = solve_ivp(held, (0, 20), y0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=np.arange(0, 20, 0.5))
    three = solve_ivp(lambda t, y: MODELS["3dof"].rhs(y, Inputs(-0.6, 0.1), boat, env, wind, current),
                      (0, 20), y0[:6], method="DOP853", rtol=1e-10, atol=1e-12, t_eval=np.arange(0, 20, 0.5))
    assert np.allclose(six.y[:6], three.y, rtol=1e-7, atol=1e-7)
    assert abs(three.y[2, -1] - three.y[2, 0]) > 0.5


def test_4dof_upright_has_the_3dof_derivatives(rng, env):
    planar = _random_states("3dof", rng, 200)
    four = np.concatenate([planar, np.zeros((200, 2))], axis=1)
    inputs = Inputs(rng.uniform(-1.5, 1.5, 200), rng.uniform(-0.6, 0.6, 200))
    wind = np.asarray([-4.0, 1.0, 0.0])
    d3 = MODELS["3dof"].rhs(planar, inputs, DEFAULT_BOAT, env, wind, STILL)
    d4 = MODELS["4dof"].rhs(four, inputs, DEFAULT_BOAT, env, wind, STILL)
    assert np.allclose(d4[:, :6], d3, rtol=1e-12, atol=1e-12)


def test_4dof_tends_to_3dof_as_roll_stiffens():
    """Scaling the roll restoring arm by k (damping ratio kept), the gap to 3-DOF shrinks like 1/k.  Over
    30 s: the ratios are those of 60 s runs to 1 %, the last gap 0.99e-3 (1.56e-3 over 60 s)."""
    solver = Solver(method="DOP853", max_step=0.5, rtol=1e-9, atol=1e-11)
    reference = run("3dof", solver=solver, t_final=30.0)
    errors = []
    h = DEFAULT_BOAT.hull
    for factor in (3.0, 10.0, 30.0):
        stiff = with_hull(
            DEFAULT_BOAT,
            l_phi=h.l_phi * factor,
            rotational_linear=(h.rotational_linear[0] * math.sqrt(factor),) + h.rotational_linear[1:],
        )
        four = run("4dof", stiff, solver=solver, t_final=30.0)
        errors.append(max(np.max(np.abs(four[n] - reference[n])) for n in ("psi", "u", "v")))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > 2.5), errors  # 1/k convergence: ratio 10/3 per step
    assert errors[-1] < 1.3e-3


def test_6dof_floats_and_heaves_at_its_hydrostatic_frequency(env):
    boat = complete_six_dof(DEFAULT_BOAT, env)
    s = boat.six_dof
    result = run(
        "6dof",
        boat,
        wind=Wind(0.0, 0.0),
        initial={"z": 0.02},
        delta_s=0.0,
        delta_r=0.0,
        t_final=8.0,
        output_dt=0.01,
    )
    stiffness = env.rho_water * env.g * s.waterplane_area
    omega_n = math.sqrt(stiffness / s.m33)
    zeta = s.heave_damping / (2 * math.sqrt(stiffness * s.m33))
    assert zeta == pytest.approx(0.2)
    z, t = result["z"], result.t
    crossings = t[1:][np.diff(np.sign(z)) != 0]
    half_period = np.mean(np.diff(crossings[:4]))
    assert half_period == pytest.approx(math.pi / (omega_n * math.sqrt(1 - zeta**2)), rel=0.05)
    assert abs(z[-1]) < 1e-4
    at_rest = run("6dof", boat, wind=Wind(0.0, 0.0), initial={}, delta_s=0.0, delta_r=0.0, t_final=20.0)
    assert max(np.max(np.abs(at_rest[n])) for n in MODELS["6dof"].state_names) < 1e-9


def test_4dof_rolls_at_the_metacentric_frequency(env):
    h = DEFAULT_BOAT.hull
    result = run("4dof", wind=Wind(0.0, 0.0), initial={"phi": 0.05}, delta_s=0.0, delta_r=0.0, t_final=10.0,
                 output_dt=0.01)
    omega_n = math.sqrt(h.m * env.g * h.l_phi / h.J11)
    zeta = h.rotational_linear[0] / (2 * math.sqrt(h.m * env.g * h.l_phi * h.J11))
    crossings = result.t[1:][np.diff(np.sign(result["phi"])) != 0]
    assert np.mean(np.diff(crossings[:4])) == pytest.approx(
        math.pi / (omega_n * math.sqrt(1 - zeta**2)), rel=0.05
    )
    assert np.max(np.abs(result["phi"][-4:])) < 0.3 * 0.05

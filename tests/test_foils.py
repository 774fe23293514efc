"""Foil coefficient models: the stall model against its formulas, the shipped table against its source,
the force (1) on the full circle, tables sampled from (11) against the paper's model on every engine, and
the numeric allocation and trim against the closed forms of (11)."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from sailsim import simulate
from sailsim.analysis.equilibrium import steady_polar
from sailsim.analysis.polar import PolarOptions, polar_scenario
from sailsim.control import allocation
from sailsim.control.heading import rudder_allocation
from sailsim.control.sail import optimal_sail_angle
from sailsim.io import load_boat, load_scenario
from sailsim.io_foils import read_table
from sailsim.physics.coefficients import MODELS, coefficients, lift_extremes, paper, stall, table
from sailsim.physics.foils import foil_force, full_angle_of_attack, model_force
from sailsim.physics.frames import foil_axes
from sailsim.presets import DEFAULT_BOAT
from sailsim.scenario import HeadingReference
from sailsim.sim import simulate_scenarios
from sailsim.sim.scenarios import batch_key

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RHO_AIR, RHO_WATER = 1.225, 1025.0
STALL_BOAT = load_boat(EXAMPLES / "stall_boat.toml")
ALPHA, CL, CD = read_table(EXAMPLES / "naca0015.csv")


def stall_foil(**changes):
    base = dict(model="stall", c0=0.02, c1=None, aspect_ratio=4.0, cl_max=1.3)
    return dataclasses.replace(DEFAULT_BOAT.sail, **{**base, **changes})


def table_foil(foil, alpha=ALPHA, cl=CL, cd=CD):
    return dataclasses.replace(
        foil,
        model="table",
        c0=None,
        c1=None,
        aspect_ratio=None,
        cl_max=None,
        cd_max=None,
        oswald=None,
        table_alpha=tuple(alpha),
        table_cl=tuple(cl),
        table_cd=tuple(cd),
    )


def sampled_from_11(foil, step_deg: float = 0.5):
    """``foil`` with a table of its own model (11) every ``step_deg`` from -180 to 180 deg."""
    alpha = np.radians(np.arange(-180.0, 180.0 + step_deg / 2, step_deg))
    alpha[0], alpha[-1] = -math.pi, math.pi
    cd, cl = paper.lift_drag_coefficients(alpha, foil.c0, foil.c1)
    return table_foil(foil, alpha, cl, cd)


def boat_of(boat, convert):
    return dataclasses.replace(
        boat, sail=convert(boat.sail), rudder=convert(boat.rudder), keel=convert(boat.keel)
    )


TABLE_11_BOAT = boat_of(DEFAULT_BOAT, sampled_from_11)


# ------------------------------------------------------------------------------------ the stall model


@pytest.mark.parametrize("aspect_ratio", [1.0, 4.0, 8.0])
def test_stall_lift_slope_at_zero_is_the_finite_wing_slope(aspect_ratio):
    foil = stall_foil(aspect_ratio=aspect_ratio, cl_max=0.5 + 0.1 * aspect_ratio)
    h = 1e-6
    slope = (coefficients(h, foil)[1] - coefficients(-h, foil)[1]) / (2 * h)
    assert slope == pytest.approx(2 * math.pi * aspect_ratio / (aspect_ratio + 2), rel=1e-9)
    # and the drag below stall is c0 plus the induced drag C_L^2 / (pi e AR)
    alpha = np.linspace(-0.9, 0.9, 101) * stall.stall_angle(foil)
    cd, cl = coefficients(alpha, foil)
    np.testing.assert_allclose(cd, foil.c0 + cl**2 / (math.pi * 0.9 * aspect_ratio), rtol=1e-13)


def test_stall_lift_peaks_at_cl_max_at_the_stall_angle():
    foil = stall_foil(cd_max=1.2)
    alpha = np.linspace(-math.pi, math.pi, 720_001)
    cd, cl = coefficients(alpha, foil)
    stall_angle = 7 * foil.cl_max / (6 * 2 * math.pi * 4 / 6)
    assert cl.max() == pytest.approx(1.3, abs=1e-9) and cl.min() == pytest.approx(-1.3, abs=1e-9)
    assert abs(alpha[np.argmax(cl)] - stall_angle) < 1e-5 and abs(alpha[np.argmin(cl)] + stall_angle) < 1e-5
    assert lift_extremes(foil) == pytest.approx((-stall_angle, stall_angle))
    assert (
        cd.max() == pytest.approx(foil.c0 + 1.2, abs=1e-9)
        and abs(abs(alpha[np.argmax(cd)]) - math.pi / 2) < 1e-5
    )


def test_stall_coefficients_are_continuous_with_a_continuous_slope_all_round():
    foil = stall_foil(cd_max=1.2)
    xs = stall.stall_angle(foil)
    joints = [xs, xs * (1 + stall.BLEND), math.pi / 2]
    h = 1e-7
    for joint in joints + [-j for j in joints]:
        for index in (0, 1):  # C_D, C_L
            below = [coefficients(joint - d, foil)[index] for d in (2 * h, h)]
            above = [coefficients(joint + d, foil)[index] for d in (h, 2 * h)]
            value = coefficients(joint, foil)[index]
            assert abs(below[1] - value) < 1e-5 and abs(above[0] - value) < 1e-5
            slope_below, slope_above = (value - below[1]) / h, (above[0] - value) / h
            assert slope_below == pytest.approx(slope_above, abs=1e-4)
    # round the circle: -pi and pi are one angle
    for index in (0, 1):
        assert coefficients(math.pi, foil)[index] == pytest.approx(
            coefficients(-math.pi, foil)[index], abs=1e-15
        )
        ends = [coefficients(a, foil)[index] for a in (math.pi - h, -math.pi + h)]
        assert (coefficients(math.pi, foil)[index] - ends[0]) / h == pytest.approx(
            (ends[1] - coefficients(-math.pi, foil)[index]) / h, abs=1e-4
        )


def test_stall_is_the_flat_plate_beyond_stall_odd_in_lift_even_in_drag(rng):
    foil = stall_foil(cd_max=1.18, oswald=0.8)
    beyond = stall.stall_angle(foil) * (1 + stall.BLEND)
    alpha = rng.uniform(beyond, math.pi, 500) * rng.choice([-1.0, 1.0], 500)
    cd, cl = coefficients(alpha, foil)
    np.testing.assert_allclose(cl, 1.18 / 2 * np.sin(2 * alpha), rtol=0, atol=1e-15)
    np.testing.assert_allclose(cd, 0.02 + 1.18 * np.sin(alpha) ** 2, rtol=0, atol=1e-15)
    any_alpha = rng.uniform(-math.pi, math.pi, 500)
    cd_plus, cl_plus = coefficients(any_alpha, foil)
    cd_minus, cl_minus = coefficients(-any_alpha, foil)
    np.testing.assert_array_equal(cl_minus, -cl_plus)
    np.testing.assert_array_equal(cd_minus, cd_plus)
    # the direction given by the force kernel gives the same numbers as the angle alone
    given = coefficients(any_alpha, foil, (np.cos(any_alpha), np.sin(any_alpha)))
    np.testing.assert_allclose(given, (cd_plus, cl_plus), rtol=0, atol=1e-15)


def test_stall_defaults_and_the_paper_model_through_the_registry():
    defaults = coefficients(0.7, stall_foil())
    assert defaults == coefficients(0.7, stall_foil(oswald=0.9, cd_max=2.0))
    alpha = np.linspace(-3, 3, 61)
    assert all(
        np.array_equal(a, b)
        for a, b in zip(
            coefficients(alpha, DEFAULT_BOAT.sail), paper.lift_drag_coefficients(alpha, 0.05, 1.0)
        )
    )


# ------------------------------------------------------------------------------------ the force of any model


def test_the_force_of_any_model_with_the_coefficients_of_11_is_the_closed_form(rng, monkeypatch):
    """The general force (1) on the full circle, given (11)'s coefficients as a model of its own, is the
    closed form of :func:`foil_force`: the lift direction and the reverse flow are right."""
    monkeypatch.setitem(MODELS, "paper-as-any", paper)
    sail = dataclasses.replace(DEFAULT_BOAT.sail, model="paper-as-any")
    va = rng.normal(size=(2000, 3))
    chord, normal = foil_axes(rng.uniform(-math.pi, math.pi, 2000))
    np.testing.assert_allclose(
        model_force(0.36, sail, va, chord, normal),
        foil_force(0.36, 0.05, 1.0, va, normal),
        rtol=0,
        atol=1e-13,
    )


@pytest.mark.parametrize(
    "foil", [stall_foil(cd_max=1.2), table_foil(DEFAULT_BOAT.rudder)], ids=["stall", "table"]
)
def test_force_is_drag_along_and_lift_across_the_flow(foil, rng):
    va = rng.normal(size=(1000, 3))
    va[:, 2] *= 0.2
    chord, normal = (axis.array() for axis in foil_axes(rng.uniform(-math.pi, math.pi, 1000)))
    force = model_force(0.5, foil, va, chord, normal).array()
    drag, lift = coefficients(full_angle_of_attack(va, chord, normal), foil)
    speed = np.linalg.norm(va, axis=-1)
    along = np.sum(force * va, axis=-1) / speed
    np.testing.assert_allclose(along, -0.5 * drag * speed**2, rtol=1e-10)
    across = force - along[:, None] * va / speed[:, None]
    np.testing.assert_allclose(
        np.linalg.norm(across, axis=-1), 0.5 * np.abs(lift) * speed**2, rtol=1e-9, atol=1e-12
    )
    # positive lift pushes towards j where the flow comes from the leading edge, towards -j from the trailing
    leading = np.sign(np.sum(va * chord, axis=-1))
    assert np.all(np.sign(np.sum(across * normal, axis=-1)) * np.sign(lift) * leading >= 0)
    # mirrored flow (v . j reversed) gives the mirrored force: C_L odd, C_D even
    mirror = va - 2 * np.sum(va * normal, axis=-1)[:, None] * normal
    mirrored = model_force(0.5, foil, mirror, chord, normal).array()
    np.testing.assert_allclose(
        mirrored, force - 2 * np.sum(force * normal, axis=-1)[:, None] * normal, atol=1e-12
    )
    assert np.allclose(model_force(0.5, foil, np.zeros((3, 3)), chord[:3], normal[:3]), 0.0)


def test_the_simplified_force_is_refused_for_other_models():
    with pytest.raises(ValueError, match="model .11. only"):
        model_force(0.5, stall_foil(), np.ones(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), exact=False)


# ------------------------------------------------------------------------------------ tables


def test_the_shipped_table_is_its_published_source():
    """Sheldahl and Klimas (1981), NACA 0015 at Re = 160,000, read off the report's table."""
    source = {
        0: (0.0, 0.0115),
        10: (0.8322, 0.0233),
        14: (0.2371, 0.1040),
        30: (0.8550, 0.5700),
        45: (1.0500, 1.0750),
        90: (0.0900, 1.8000),
        160: (-0.6350, 0.3200),
        180: (0.0, 0.0250),
    }
    foil = table_foil(DEFAULT_BOAT.rudder)
    for degrees, (cl, cd) in source.items():
        for sign in (1.0, -1.0):
            got_cd, got_cl = coefficients(math.radians(sign * degrees), foil)
            assert got_cl == pytest.approx(sign * cl, abs=1e-12) and got_cd == pytest.approx(cd, abs=1e-12)
    assert len(ALPHA) == 2 * 58 + 1 and ALPHA[0] == -math.pi and ALPHA[-1] == math.pi


def test_table_interpolation_is_the_shape_preserving_cubic(rng):
    foil = table_foil(DEFAULT_BOAT.rudder)
    alpha = rng.uniform(ALPHA[1], ALPHA[-2], 5000)
    cd, cl = coefficients(alpha, foil)
    np.testing.assert_allclose(cl, PchipInterpolator(ALPHA, CL)(alpha), rtol=0, atol=1e-14)
    np.testing.assert_allclose(cd, PchipInterpolator(ALPHA, CD)(alpha), rtol=0, atol=1e-14)
    # no overshoot: between two angles the lift stays within their values
    grid = np.linspace(-math.pi, math.pi, 100_001)
    values = coefficients(grid, foil)[1]
    k = np.clip(np.searchsorted(ALPHA, grid, side="right") - 1, 0, len(ALPHA) - 2)
    low, high = np.minimum(CL[k], CL[k + 1]), np.maximum(CL[k], CL[k + 1])
    assert np.all(values >= low - 1e-12) and np.all(values <= high + 1e-12)
    assert np.degrees(lift_extremes(foil)) == pytest.approx((-10.0, 10.0))


def test_tables_per_boat_in_a_batch_and_under_jax(rng):
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    scales = np.array([0.8, 1.0, 1.3])
    per_boat = table_foil(DEFAULT_BOAT.rudder, cl=CL)
    per_boat = dataclasses.replace(
        per_boat,
        table_cl=scales[:, None] * CL,
        table_cd=np.tile(CD, (3, 1)),
        table_alpha=np.tile(ALPHA, (3, 1)),
    )
    alpha = rng.uniform(-math.pi, math.pi, (3, 50))
    cd, cl = table.interpolate(
        alpha, per_boat.table_alpha[:, None], (per_boat.table_cd[:, None], per_boat.table_cl[:, None])
    )
    one = table_foil(DEFAULT_BOAT.rudder)
    for k in range(3):
        alone_cd, alone_cl = coefficients(alpha[k], one)
        np.testing.assert_allclose(cl[k], scales[k] * alone_cl, rtol=0, atol=1e-14)
        np.testing.assert_allclose(cd[k], alone_cd, rtol=0, atol=1e-14)
    # the general search-based interpolation equals the bucketed lookup of a shared table, and so does JAX
    flat = rng.uniform(-math.pi, math.pi, 2000)
    bucketed = coefficients(flat, one)
    general = table.interpolate(flat, ALPHA, (CD, CL))
    traced = jax.jit(
        lambda a: table.interpolate(
            a, jax.numpy.asarray(ALPHA), (jax.numpy.asarray(CD), jax.numpy.asarray(CL))
        )
    )(flat)
    for a, b, c in zip(bucketed, general, traced):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.asarray(c), b, rtol=0, atol=1e-14)


# ------------------------------------------------------------------------------------ allocation and trim


def test_numeric_allocation_is_the_closed_form_under_11(rng):
    u = np.concatenate([rng.uniform(-4, 4, 3000), [0.0]])
    speed = np.concatenate([rng.uniform(0.0, 3.0, 3000), [1.0]])
    closed, closed_saturated = rudder_allocation(u, speed, DEFAULT_BOAT, RHO_WATER)
    for numeric in (
        allocation.rudder_allocation(u, speed, DEFAULT_BOAT, RHO_WATER, 0.1),
        allocation.rudder_allocation(u, speed, _per_boat(DEFAULT_BOAT, len(u)), RHO_WATER, 0.1),
    ):
        np.testing.assert_allclose(numeric[0], closed, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(numeric[1], closed_saturated)
    assert 0.1 < closed_saturated.mean() < 0.9  # both regimes tested


def _per_boat(boat, count):
    """``boat`` with per-boat arrays (equal values) in its limits: the general, searching path."""
    limits = dataclasses.replace(
        boat.limits,
        delta_r_max=np.full(count, boat.limits.delta_r_max),
        delta_s_max=np.full(count, boat.limits.delta_s_max),
    )
    return dataclasses.replace(boat, limits=limits)


@pytest.mark.parametrize("limit", [math.pi / 2, 1.0, 0.3])
def test_numeric_trim_is_the_closed_form_under_11(rng, limit):
    """Away from dead downwind, where the rule's two maxima (beta/2 and beta/2 +- pi) tie."""
    beta = rng.uniform(-math.radians(170), math.radians(170), 3000)
    v_as = (
        np.stack([np.cos(beta), np.sin(beta), 0.1 * rng.normal(size=3000)], axis=-1)
        * rng.uniform(0.5, 8, 3000)[:, None]
    )
    closed = optimal_sail_angle(v_as, DEFAULT_BOAT.sail, RHO_AIR, limit)
    np.testing.assert_allclose(
        allocation.sail_angle(v_as, DEFAULT_BOAT.sail, limit), closed, rtol=0, atol=1e-6
    )
    np.testing.assert_allclose(
        allocation.search(v_as, DEFAULT_BOAT.sail, np.full(3000, limit)), closed, rtol=0, atol=1e-6
    )


def _drive(delta, v_as, sail):
    beta = np.arctan2(v_as[:, 1], v_as[:, 0])[:, None]
    delta = np.broadcast_to(delta, (len(v_as),) + np.shape(delta)[-1:])
    drag, lift = coefficients((delta - beta + math.pi) % (2 * math.pi) - math.pi, allocation.with_axis(sail))
    return -(lift * np.sin(beta) + drag * np.cos(beta))


@pytest.mark.parametrize(
    ("sail", "tolerance"),
    [(STALL_BOAT.sail, 1e-4), (table_foil(DEFAULT_BOAT.sail), 2e-3)],
    ids=["stall", "table"],
)
def test_numeric_trim_beats_every_angle_of_a_fine_grid(sail, tolerance, rng):
    """The drive coefficient ``F_s,1 / (lambda |v|^2)`` of the trim's angle is within ``tolerance`` of the
    best of 0.05 deg steps (a table's interpolant has small wiggles of its own between its angles)."""
    v_as = rng.normal(size=(1500, 3))
    grid = np.radians(np.arange(-90.0, 90.0001, 0.05))
    best = _drive(grid[None, :], v_as, sail).max(axis=-1)
    for trimmed in (
        allocation.sail_angle(v_as, sail, math.pi / 2),
        allocation.search(v_as, sail, math.pi / 2),
    ):
        assert np.all(np.abs(trimmed) <= math.pi / 2)
        assert np.all(
            _drive(trimmed[:, None], v_as, sail)[:, 0] >= best - tolerance * np.maximum(np.abs(best), 0.1)
        )


@pytest.mark.parametrize("boat", [STALL_BOAT, boat_of(DEFAULT_BOAT, table_foil)], ids=["stall", "table"])
def test_numeric_allocation_inverts_the_lift_and_saturates_beyond_its_extremes(boat, rng):
    u = rng.uniform(-6, 6, 4000)
    speed = rng.uniform(0.0, 3.0, 4000)
    rudder, hull = boat.rudder, boat.hull
    target = -hull.J33 * u / (0.5 * RHO_WATER * rudder.area * rudder.r * np.maximum(speed, 0.1) ** 2)
    low, high = lift_extremes(rudder)
    for delta, saturated in (
        allocation.rudder_allocation(u, speed, boat, RHO_WATER, 0.1),
        allocation.rudder_allocation(u, speed, _per_boat(boat, len(u)), RHO_WATER, 0.1),
    ):
        lift = coefficients(delta, rudder)[1]
        np.testing.assert_allclose(lift[~saturated], target[~saturated], rtol=0, atol=1e-3)
        at_extreme = saturated & (np.abs(delta) < boat.limits.delta_r_max)
        assert np.all(np.isclose(delta[at_extreme], low) | np.isclose(delta[at_extreme], high))
        assert np.all(np.abs(lift[saturated]) <= np.abs(target[saturated]) + 1e-12)
        assert 0.1 < saturated.mean() < 0.9


# ---------------------------------------------------------------------------- (11) as a table, every engine


@pytest.fixture(scope="module")
def short_fig4():
    """The Fig. 4 case cut to 40 s with its step at 20 s."""
    scenario = load_scenario(EXAMPLES / "step_response.toml")
    reference = HeadingReference(times=(0.0, 20.0), headings=(math.pi / 2, math.pi / 4))
    return dataclasses.replace(
        scenario,
        t_final=40.0,
        output_dt=0.5,
        control=dataclasses.replace(scenario.control, reference=reference),
    )


def _close(table_rows, paper_rows, names):
    for k, name in enumerate(names):
        scale = max(np.abs(paper_rows[..., k]).max(), 1e-9)
        assert np.abs(table_rows[..., k] - paper_rows[..., k]).max() <= 1e-3 * scale, name


def _engine(scenario, engine: str):
    return dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, engine=engine))


def test_a_table_sampled_from_11_reproduces_the_papers_trajectories_on_scipy(short_fig4):
    """Every foil a table of its own (11) every 0.5 deg: the Fig. 4 trajectories of ``sailsim.simulate``
    agree to 1e-3 of each column's scale, on scipy and on its JAX engine (the controller allocates and
    trims numerically for the tables, by the closed forms for (11))."""
    names = ("x", "y", "psi", "u", "v", "r", "delta_s", "delta_r")
    reference = simulate(_engine(short_fig4, "numpy"))
    engines = ["numpy"] + (["jax"] if importlib.util.find_spec("jax") else [])
    for engine in engines:
        result = simulate(_engine(dataclasses.replace(short_fig4, boat=TABLE_11_BOAT), engine))
        assert result.success, engine
        _close(np.stack([result[n] for n in names], -1), np.stack([reference[n] for n in names], -1), names)


def test_a_table_sampled_from_11_reproduces_the_papers_polar_and_runs_on_every_engine():
    """The steady-state polar, and the paper's polar method (optimal sail, 5 m/s, runs holding their
    heading, cut to 20 s and their last 5 s) on scipy, NumPy and JAX: speeds within 0.5 % of the paper
    model's, and the runs of the batched engines within 1e-3 of each column's scale.  (Measured, as over
    40 s and their last 10 s: speeds within 2e-5, columns within 0.45e-3 of their scale.)"""
    tws, twa = np.array([3.0, 5.0]), np.radians(np.arange(30.0, 181.0, 15.0))
    paper_polar, table_polar = steady_polar(DEFAULT_BOAT, tws, twa), steady_polar(TABLE_11_BOAT, tws, twa)
    assert paper_polar.sailable.all() and np.array_equal(table_polar.sailable, paper_polar.sailable)
    np.testing.assert_allclose(table_polar.speed, paper_polar.speed, rtol=5e-3)
    options = dataclasses.replace(PolarOptions(), t_final=20.0, window=5.0, k4=0.2)
    angles = np.radians([50.0, 90.0, 150.0])
    cases = {
        name: [polar_scenario(boat, "3dof", options, 5.0, a, "optimal") for a in angles]
        for name, boat in (("paper", DEFAULT_BOAT), ("table", TABLE_11_BOAT))
    }

    def scipy_speeds(runs):
        results = [simulate(_engine(case, "numpy")) for case in runs]
        return np.array([np.mean(r["speed"][r.t >= 15.0]) for r in results])

    speeds = {name: scipy_speeds(runs[::2]) for name, runs in cases.items()}
    np.testing.assert_allclose(speeds["table"], speeds["paper"], rtol=5e-3)

    def batched(runs, backend):
        return simulate_scenarios(runs, dt=0.1, backend=backend, mean_window=5.0, record_every=20)

    # each batched engine's table runs against the paper model's runs on NumPy (JAX's are NumPy's to 1e-8
    # on the paper model: tests/test_controller_interface.py, tests/test_jax_backend.py)
    paper = batched(cases["paper"], "numpy")
    np.testing.assert_allclose(paper.means["speed"][::2], speeds["paper"], rtol=2e-2)
    tables = {}
    for backend in ("numpy", "jax"):
        if backend == "jax":
            pytest.importorskip("jax")
        tables[backend] = table = batched(cases["table"], backend)
        np.testing.assert_allclose(table.means["speed"], paper.means["speed"], rtol=5e-3)
        _close(table.states, paper.states, paper.state_names)
        _close(table.delta_s, paper.delta_s, ("delta_s",))
    # one table for all boats: JAX looks its sail trim and rudder inverse up as NumPy does (the compiled
    # run keeps the foils static), so the two engines agree to rounding, not only to the trim's tolerance
    # (the search against the look-up: 6e-7 rad of sail angle)
    for name in ("states", "delta_s", "delta_r"):
        np.testing.assert_allclose(getattr(tables["jax"], name), getattr(tables["numpy"], name), rtol=0,
                                   atol=1e-8 if name == "states" else 1e-9, err_msg=name)


def test_the_steady_polar_with_stall_aware_foils():
    """With any model: sailable from 30 deg off the wind on, faster upwind than the paper's foils (the sail's
    lift slope is twice (11)'s), and the trim found by the equilibrium solver within the sail's travel."""
    tws, twa = np.array([5.0]), np.radians(np.arange(30.0, 181.0, 10.0))
    stall_polar, paper_polar = steady_polar(STALL_BOAT, tws, twa), steady_polar(DEFAULT_BOAT, tws, twa)
    assert stall_polar.sailable.all()
    upwind = twa <= math.radians(60.0)
    assert np.all(stall_polar.speed[0, upwind] > 1.2 * paper_polar.speed[0, upwind])
    assert np.all(np.abs(stall_polar.delta_r) < math.radians(10.0))


# ------------------------------------------------------------------------------------ closed loop with stall


def test_the_heading_controller_settles_the_fig4_step_with_stall_aware_foils():
    """The Fig. 4 case on the stall boat (scipy path): each step settles within the 2 % band (measured:
    see the README), the rudder within its stall angle, and JAX agrees with NumPy."""
    from test_control import BAND, step_figures

    scenario = dataclasses.replace(load_scenario(EXAMPLES / "step_response.toml"), boat=STALL_BOAT)
    result = simulate(_engine(scenario, "numpy"))
    assert result.success
    first = step_figures(result, 0.0, 50.0, 0.0, math.pi / 2)
    second = step_figures(result, 50.0, 100.01, math.pi / 2, math.pi / 4)
    for (settle, overshoot, after), step in zip((first, second), (math.pi / 2, math.pi / 4)):
        assert settle <= 35.0 and overshoot <= 0.12 and after <= BAND * step
    stall_angle = lift_extremes(STALL_BOAT.rudder)[1]
    assert np.abs(result["delta_r"]).max() <= stall_angle + 1e-9
    assert abs(result["psi"][-1] - math.pi / 4) < 3e-3
    # NumPy looks the trim up in a table of the search JAX does each time: over 10 s they agree to 1e-4
    cut = dataclasses.replace(scenario, t_final=10.0)
    runs = [simulate_scenarios([cut], dt=0.05, backend=b).final[0] for b in ("numpy", "jax")]
    np.testing.assert_allclose(runs[1], runs[0], rtol=1e-4, atol=1e-6)


def test_boats_of_different_foil_models_are_different_batches(short_fig4):
    stalling = dataclasses.replace(short_fig4, boat=STALL_BOAT)
    assert batch_key(stalling) != batch_key(short_fig4)
    with pytest.raises(ValueError, match="batch keys"):
        simulate_scenarios([short_fig4, stalling], dt=0.05)
    from sailsim.sim.batch import stack_boats

    with pytest.raises(ValueError, match="share each foil's coefficient model"):
        coefficients(0.1, stack_boats([DEFAULT_BOAT, STALL_BOAT]).sail)

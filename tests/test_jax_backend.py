"""The JAX path gives the NumPy engine's numbers; without JAX it says which extra to install."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from sailsim.control import Command
from sailsim.physics.frames import namespace, wind_velocity
from sailsim.presets import DEFAULT_BOAT
from sailsim.scenario import Actuators
from sailsim.sim.batch import METHODS, broadcast_boat, rk_step, simulate_batch
from sailsim.sim.jax_backend import simulate_batch_jax


def test_jax_and_numpy_paths_agree(monkeypatch):
    """4-DOF, per-boat boats, wind and angles, servos, a sampled controller written against the array
    namespace, a failing boat, history and means: the same numbers to 1e-9.  Compiled through the jaxpr
    rewrite (``vectorise=True``: a run this short would get the plain program).  ``vectorise=None``
    compiles through the rewrite from VECTORISE_FROM boat-steps on a CPU, the plain program below; the
    same numbers either way (to the sin's and cos's rounding)."""
    jax = pytest.importorskip("jax")
    from sailsim.sim import jax_backend

    compile_run, asked = jax_backend._compiled, []
    monkeypatch.setattr(jax_backend, "_compiled",
                        lambda static, skeleton, vectorise: asked.append(vectorise)
                        or compile_run(static, skeleton, vectorise))

    class Controller:  # sampled at 2 Hz, written against the observation's array namespace
        period = 0.5

        def init(self, observation):
            return None

        def step(self, state, t, observation):
            xp = namespace(observation.psi)
            return state, Command(0.7, xp.where(t >= 4.0, 0.05, -0.05) - 0.1 * observation.r)

    rng = np.random.default_rng(11)
    state0 = np.zeros((4, 8))
    state0[:, 3] = rng.uniform(0.2, 1.0, 4)
    state0[3, 3] = 1e200
    options = dict(t_final=10.0, dt=0.05, wind=wind_velocity(rng.uniform(3, 8, 4), rng.uniform(-3, 3, 4)),
                   current=(0.1, 0.0, 0.0), controller=Controller(),
                   actuators=Actuators(kind="servo"), record_every=20, mean_window=2.0,
                   mean_columns=("u", "phi", "speed", "delta_r"))
    boat = broadcast_boat(
        DEFAULT_BOAT,
        {
            "sail.area": [0.4, 0.59, 0.8, 0.59],
            "hull.m22": [20.0, 26.4, 30.0, 26.4],
            "hull.resistance_linear": rng.uniform(0.1, 3.0, (4, 3)),
        },
    )
    reference = simulate_batch("4dof", boat, state0, **options)
    compiled = simulate_batch_jax("4dof", boat, state0, vectorise=True, **options)
    assert asked == [True]
    assert compiled.success.tolist() == reference.success.tolist() == [True, True, True, False]
    np.testing.assert_allclose(compiled.t_failed, reference.t_failed)
    for name in ("states", "delta_s", "delta_r", "final", "final_delta_s", "final_delta_r"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(reference, name), rtol=1e-9, atol=1e-12,
                                   err_msg=name)
    for name, value in reference.means.items():
        np.testing.assert_allclose(compiled.means[name], value, rtol=1e-9, atol=1e-12, err_msg=name)

    # the default: the rewrite on a CPU from VECTORISE_FROM boat-steps (4 boats, 200 steps here)
    cpu = jax.default_backend() == "cpu"
    monkeypatch.setattr(jax_backend, "VECTORISE_FROM", 4 * 200)
    default = simulate_batch_jax("4dof", boat, state0, **options)
    monkeypatch.setattr(jax_backend, "VECTORISE_FROM", 4 * 200 + 1)
    plain = simulate_batch_jax("4dof", boat, state0, **options)
    assert asked == [True, cpu, False]
    for result in (default, plain):
        for name in ("states", "final", "delta_s", "delta_r"):
            np.testing.assert_allclose(getattr(result, name), getattr(compiled, name), rtol=1e-13, atol=1e-13,
                                       err_msg=name)
        assert result.success.tolist() == compiled.success.tolist()
        for name, value in compiled.means.items():
            np.testing.assert_allclose(result.means[name], value, rtol=1e-13, atol=1e-13, err_msg=name)

    # other parameter values, same shapes: the compiled run is reused and gives the new numbers
    hits = compile_run.cache_info().hits
    options["wind"] = 1.2 * options["wind"]
    boat = broadcast_boat(boat, {"sail.area": [0.5, 0.6, 0.7, 0.59]})
    again = simulate_batch_jax("4dof", boat, state0, vectorise=True, **options)
    assert compile_run.cache_info().hits == hits + 1
    np.testing.assert_allclose(again.final, simulate_batch("4dof", boat, state0, **options).final, rtol=1e-9,
                               atol=1e-12)
    assert np.abs(again.final - compiled.final)[:3].max() > 0.1


@pytest.mark.parametrize("method", sorted(METHODS))
def test_under_jax_the_stages_are_one_traced_loop_with_the_numpy_numbers(method):
    """``rk_step`` under JAX traces the derivative once (the stages in a loop) and gives NumPy's Runge-Kutta
    step to rounding, on a derivative of sums and products only (no libm) that depends on the stage time;
    unrolled (as the vectorised program has it), the same numbers."""
    jax = pytest.importorskip("jax")
    from sailsim.sim import jax_backend

    jax_backend._jax()  # float64

    def derivative(xp, calls):
        def f(s, y):
            calls.append(s)
            return xp.stack([y[:, 1] * s, -y[:, 0] + 0.3 * y[:, 1] * y[:, 1], y[:, 0] * y[:, 1] - s], axis=1)
        return f

    y = np.array([[0.4, -1.3, 2.0], [1.7, 0.2, -0.6]])
    expected = rk_step(derivative(np, []), 1.25, y, 0.1, method)
    calls = []
    step = jax.jit(lambda t, y: rk_step(derivative(jax.numpy, calls), t, y, 0.1, method))
    np.testing.assert_allclose(step(1.25, y), expected, rtol=1e-15, atol=0)
    assert len(calls) == 1  # one stage traced
    traced = derivative(jax.numpy, [])
    unrolled = jax_backend._vectorised(jax, lambda t, y: rk_step(traced, t, y, 0.1, method))
    np.testing.assert_allclose(jax.jit(unrolled)(1.25, y), expected, rtol=1e-15, atol=0)
    loops = [e.params for e in jax.make_jaxpr(unrolled)(1.25, y).jaxpr.eqns if e.primitive.name == "scan"]
    assert [(p["length"], p["unroll"]) for p in loops] == [(len(METHODS[method][1]),) * 2]
    if method != "euler":  # a derivative for which the stages matter
        assert np.abs(expected - rk_step(derivative(np, []), 1.25, y, 0.1, "euler")).max() > 1e-4


def test_without_jax_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "jax", None)  # import jax now raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'sailsim\[jax\]'"):
        simulate_batch_jax("3dof", DEFAULT_BOAT, np.zeros((1, 6)), t_final=1.0)

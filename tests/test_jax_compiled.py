"""How the JAX engine compiles: fdlibm's sin and cos, each computed once, stacked columns kept as columns,
float32, devices."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sailsim.control import scenario_controller
from sailsim.io import load_scenario
from sailsim.physics.frames import wind_velocity
from sailsim.scenario import Sensors

jax = pytest.importorskip("jax")
from sailsim.sim.jax_backend import _jax, _vectorised, simulate_batch_jax, sincos  # noqa: E402
from sailsim.sim.programs import cache_directory  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def fig4(count: int):
    """The Fig. 4 closed loop for ``count`` boats, winds from directions in [-0.5, 0.5] rad."""
    case = load_scenario(EXAMPLES / "step_response.toml")
    state0 = np.tile([case.initial[n] for n in ("x", "y", "psi", "u", "v", "r")], (count, 1))
    wind = wind_velocity(case.wind.speed, np.linspace(-0.5, 0.5, count))
    return case, state0, wind


#: The Fig. 4 batch's options: 5 s, the states every second, the means over the last one.
FIG4 = dict(t_final=5.0, dt=0.05, record_every=20, mean_window=1.0, mean_columns=("u", "speed"))


def fig4_run(count: int, **options):
    """:func:`fig4` for ``count`` boats run with the options of ``FIG4`` on the JAX engine."""
    case, state0, wind = fig4(count)
    controller = scenario_controller(case.control, None, case.boat, case.environment)
    return simulate_batch_jax("3dof", case.boat, state0, wind=wind, controller=controller, **FIG4, **options)


@pytest.fixture(scope="module")
def fig4_64():
    """The Fig. 4 batch of 64 boats in float64 on one device (compiled once for the tests that use it)."""
    return fig4_run(64)


def test_sincos_is_within_two_ulp_of_libm_and_exact_at_multiples_of_half_pi():
    _jax()
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-s, s, 200_000) for s in (1e-6, 1.0, 10.0, 1e3, 1e6)])
    k = np.arange(-10_000, 10_000) * (np.pi / 2)
    # one compiled call for the three sets: random, multiples of pi/2, special values
    both = np.asarray(jax.jit(lambda v: sincos(jax.numpy, v))(np.concatenate([x, k, [np.nan, np.inf, -np.inf,
                                                                                    0.0]])))
    (sin, cos), multiples, special = both[:, :x.size], both[:, x.size:-4], both[:, -4:]
    for value, reference in ((sin, np.sin(x)), (cos, np.cos(x))):
        assert np.all(np.abs(value - reference) <= 2 * np.spacing(np.abs(reference)))
        assert np.mean(value == reference) > 0.8  # mostly the same double
    np.testing.assert_array_equal(multiples[0], np.sin(k))
    np.testing.assert_array_equal(multiples[1], np.cos(k))
    assert np.isnan(special[:, :3]).all() and special[:, 3].tolist() == [0.0, 1.0]


def test_vectorised_keeps_stacked_columns_and_replaces_float64_sin_and_cos():
    """A state stacked from columns, stepped elementwise and sliced again: the rewritten jaxpr has no
    stack, no concatenation and no sin or cos primitive left, and gives the plain function's numbers to
    the sin's rounding."""
    _jax()
    jnp = jax.numpy

    def step(y):
        psi, u = y[:, 0], y[:, 1]
        rate = jnp.stack([u * jnp.cos(psi), jnp.sin(psi) - 0.1 * u], axis=1)
        new = y + 0.05 * rate
        return jnp.where(jnp.all(jnp.isfinite(new), axis=1)[:, None], new, y)[:, 1]

    y = np.random.default_rng(0).uniform(-4.0, 4.0, (1000, 2))
    y[3, 0] = np.inf
    rewritten = _vectorised(jax, step)
    primitives = {eqn.primitive.name for eqn in jax.make_jaxpr(rewritten)(y).jaxpr.eqns}
    assert not primitives & {"stack", "concatenate", "sin", "cos"}, primitives
    np.testing.assert_allclose(jax.jit(rewritten)(y), jax.jit(step)(y), rtol=1e-15, atol=1e-15)
    assert jax.jit(rewritten)(y)[3] == y[3, 1]  # the non-finite row kept its state, as the plain one


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_vectorised_computes_a_shared_sine_once(dtype):
    """A sine read by three fused loops (each ending in a square root) is computed once, not copied into
    each of them: XLA's optimised program holds one sine and one cosine (float64: fdlibm's, one rounding to
    the quadrant each; float32: XLA's own), and the numbers are the plain function's."""
    import re

    _jax()
    jnp = jax.numpy

    def f(y):
        sin = jnp.sin(y[:, 0])
        return (jnp.sqrt(sin + y[:, 1]), jnp.sqrt(sin * y[:, 2]), jnp.sqrt(sin - y[:, 3]) / y[:, 1],
                jnp.cos(y[:, 0]) / y[:, 2])

    y = np.random.default_rng(2).uniform(1.0, 2.0, (1000, 4)).astype(dtype)
    with jax.enable_x64(dtype == "float64"):
        rewritten = jax.jit(_vectorised(jax, f))
        program = rewritten.lower(y).compile().as_text()
        values, plain = rewritten(y), jax.jit(f)(y)
    operations = ("round-nearest-even", "sine", "cosine")
    counts = {op: len(re.findall(rf"= \S+ {op}\(", program)) for op in operations}
    assert counts == ({"round-nearest-even": 2, "sine": 0, "cosine": 0} if dtype == "float64" else
                      {"round-nearest-even": 0, "sine": 1, "cosine": 1}), counts
    rtol = 1e-15 if dtype == "float64" else 0.0
    for value, reference in zip(values, plain):
        np.testing.assert_allclose(value, reference, rtol=rtol, atol=0.0)


def test_vectorised_shifts_a_sine_by_a_scalar():
    """The sine and cosine of a column less a scalar laid along it (a heading error ``psi - psi_r``) come
    from the column's and the scalar's: XLA's program holds one fdlibm sine and cosine of a column (one
    rounding to the quadrant each), and the numbers are the plain function's to the rounding of its
    argument ``psi - psi_r`` (|psi| < 20 rad, values times |y| < 20)."""
    import re

    _jax()
    jnp = jax.numpy

    def f(y, t):
        psi = y[:, 0]
        error = psi - (0.3 * t + jnp.zeros_like(psi))
        return jnp.sin(error) * y[:, 1], jnp.cos(error) * y[:, 1], jnp.sqrt(jnp.cos(psi) + 2.0)

    y = np.random.default_rng(4).uniform(-20.0, 20.0, (1000, 2))
    rewritten = jax.jit(_vectorised(jax, f))
    program = rewritten.lower(y, 1.7).compile().as_text()
    assert len(re.findall(r"= f64\[1000\]\{0\} round-nearest-even\(", program)) == 2
    for value, reference in zip(rewritten(y, 1.7), jax.jit(f)(y, 1.7)):
        np.testing.assert_allclose(value, reference, rtol=0.0, atol=2 * np.spacing(20.0) * 20.0)


def test_vectorised_keeps_a_wide_array_whole():
    """A 721-row table laid beside a state's columns (as JAX's searchsorted does in a foil table's look-up)
    stays one (N, 727) array: kept as 727 columns, each elementwise operation on it would become 727 (the
    program XLA then crashed on)."""
    _jax()
    jnp = jax.numpy
    grid = np.linspace(-np.pi, np.pi, 721)

    def look_up(y):
        wide = jnp.concatenate([jnp.broadcast_to(grid, (y.shape[0], 721)), y], axis=1)
        return jnp.sum((jnp.abs(wide - 1.0) < 0.5).astype(float), axis=1)

    y = np.random.default_rng(1).uniform(-3.0, 3.0, (50, 6))
    rewritten = jax.make_jaxpr(_vectorised(jax, look_up))(y).jaxpr
    assert len(rewritten.eqns) < 20, len(rewritten.eqns)
    np.testing.assert_array_equal(jax.jit(_vectorised(jax, look_up))(y), look_up(y))


def test_float32_follows_the_float64_run_and_refuses_sensors(fig4_64):
    case, state0, wind = fig4(64)
    controller = scenario_controller(case.control, None, case.boat, case.environment)
    options = dict(wind=wind, controller=controller, **FIG4)
    double, single = fig4_64, fig4_run(64, dtype="float32")
    assert single.final.dtype == single.states.dtype == np.float64
    assert single.success.all()
    np.testing.assert_allclose(single.states, double.states, rtol=1e-5, atol=1e-5)
    assert 0.0 < np.abs(single.final - double.final).max() < 1e-4  # float32 rounding, not float64's
    np.testing.assert_allclose(single.means["speed"], double.means["speed"], rtol=1e-5)
    with pytest.raises(ValueError, match="float32.*sensors"):
        simulate_batch_jax("3dof", case.boat, state0, dtype="float32", sensors=Sensors(), **options)
    with pytest.raises(ValueError, match="dtype 'float16'"):
        simulate_batch_jax("3dof", case.boat, state0, dtype="float16", **options)


_TWO_DEVICES = """
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_jax_compiled import fig4_run
from sailsim.sim import jax_backend, programs
from sailsim.sim.jax_backend import _jax, _placed
jax = _jax()
placed = {{count: _placed(jax, [], np.zeros((count, 6)), count)[1] for count in (64, 7)}}
out = {{"devices": len(jax.devices()), **{{f"devices {{count}}": len(p.sharding.device_set)
                                          if hasattr(p, "sharding") else 1 for count, p in placed.items()}}}}
one = jax.device_put(np.asarray(placed[64]), jax.devices()[0])  # the same array on one device
out["kinds"] = programs._kind(placed[64]) != programs._kind(one)  # a stored program's key: its placement
result = fig4_run(64)
traced = []


def listen(event, duration, fun_name=None, **_):
    if event.endswith("trace_duration"):
        traced.append(fun_name)


jax.monitoring.register_event_duration_secs_listener(listen)
jax_backend._compiled.cache_clear()  # no program in memory: the run's stored program is loaded
again = fig4_run(64)
same = np.array_equal(again.states, result.states) and np.array_equal(again.final, result.final)
out.update(states=result.states.tolist(), final=result.final.tolist(), traced=traced, again=bool(same),
           means={{name: value.tolist() for name, value in result.means.items()}})
print(json.dumps(out))
"""


def test_boats_split_across_two_cpu_devices_give_the_one_device_numbers(fig4_64):
    """With JAX_NUM_CPU_DEVICES=2 (a fresh process: JAX reads it when it starts) 64 boats run 32 per device
    (7, a prime, would run on one); the states, final states and means are those of the one-device run
    here (to 1e-12: the same operations).  The split run's program is kept (its placement in its key): run
    again with no program in memory, it is loaded (only the call into it traced), with the same numbers."""
    code = _TWO_DEVICES.format(tests=str(Path(__file__).resolve().parent))
    env = {**os.environ, "JAX_NUM_CPU_DEVICES": "2", "JAX_PLATFORMS": "cpu",
           "SAILSIM_PROGRAMS": os.path.join(cache_directory(), "programs")}  # the default store, in any case
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    split = json.loads(done.stdout.splitlines()[-1])
    assert (split["devices"], split["devices 64"], split["devices 7"]) == (2, 2, 1)
    assert split["traced"] == ["call"] and split["again"] and split["kinds"]
    one = fig4_64
    np.testing.assert_allclose(np.array(split["states"]), one.states, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.array(split["final"]), one.final, rtol=1e-12, atol=1e-12)
    assert split["means"].keys() == one.means.keys()
    for name, value in one.means.items():
        np.testing.assert_allclose(np.array(split["means"][name]), value, rtol=1e-12, atol=1e-12)

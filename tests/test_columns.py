"""N boats' straight-line NumPy code (sailsim.sim.columns) gives the generic array code's numbers, bit for
bit, and gives way to it where it cannot run."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sailsim.control import scenario_controller
from sailsim.io import load_scenario
from sailsim.physics.frames import wind_velocity
from sailsim.scenario import HeadingControl
from sailsim.sim import columns, simulate_batch, simulate_scenarios
from sailsim.sim.batch import _Engine

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def cases(name: str, count: int = 3, sampled: bool = True) -> list:
    """``count`` scenarios of an example, its heading controller sampled at 10 Hz (or continuous), that
    differ in wind direction, sail area and (with a heading controller) the gain k1 and the reference's
    headings."""
    base = load_scenario(EXAMPLES / f"{name}.toml")
    control = base.control
    if isinstance(control, HeadingControl) and sampled:
        control = dataclasses.replace(control, sampling=10.0)
    out = []
    for k in range(count):
        sail = dataclasses.replace(base.boat.sail, area=base.boat.sail.area * (1 + 0.1 * k))
        law = control
        if isinstance(control, HeadingControl):
            law = dataclasses.replace(control, k1=control.k1 + 0.5 * k)
        if isinstance(control, HeadingControl) and control.reference is not None:  # (N, k) headings
            reference = dataclasses.replace(control.reference,
                                            headings=tuple(h + 0.1 * k for h in control.reference.headings))
            law = dataclasses.replace(law, reference=reference)
        wind = dataclasses.replace(base.wind, direction=base.wind.direction + 0.2 * k)
        out.append(dataclasses.replace(base, boat=dataclasses.replace(base.boat, sail=sail), control=law,
                                       t_final=20.0, wind=wind))
    return out


def runs(scenarios, monkeypatch):
    """The batch through the columns code, and through the generic code; whether each call of the columns
    code ran it (True) or left the call to the generic code (False)."""
    ran = []
    call = columns._Columns.__call__

    def spy(self, *arguments):
        out = call(self, *arguments)
        ran.append(out is not None)
        return out

    with monkeypatch.context() as patch:
        patch.setattr(columns._Columns, "__call__", spy)
        fast = simulate_scenarios(scenarios, dt=0.1, record_every=10)
    with monkeypatch.context() as patch:
        patch.setattr(_Engine, "use_columns", lambda self: None)
        generic = simulate_scenarios(scenarios, dt=0.1, record_every=10)
    return fast, generic, ran


def same(fast, generic) -> None:
    for name in ("states", "delta_s", "delta_r", "final", "success", "t_failed"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(generic, name), err_msg=name)
    for name in ("means", "outputs", "final_outputs"):
        assert getattr(fast, name).keys() == getattr(generic, name).keys()
        for key, value in getattr(generic, name).items():
            np.testing.assert_array_equal(getattr(fast, name)[key], value, err_msg=f"{name}[{key}]")


@pytest.mark.parametrize("name, sampled", [
    ("step_response", True), ("gusty_course", True), ("beam_reach", True), ("triangle", True),
    ("step_response", False), ("triangle", False)])
def test_a_batch_through_the_columns_code_is_the_generic_batch_number_for_number(name, sampled, monkeypatch):
    """Per-boat winds, sail areas and gains; a gusty wind (a function of time); an open loop; a mission's
    guidance; the heading controller sampled or continuous (its flow in the derivative): the same states,
    angles, means and controller outputs, and the columns code ran every call (the first of each kind
    checked against the generic code)."""
    fast, generic, ran = runs(cases(name, sampled=sampled), monkeypatch)
    same(fast, generic)
    assert ran and all(ran)


def test_a_boat_that_breaks_down_in_a_continuous_batch_fails_alone_as_on_the_generic_code(monkeypatch):
    """One boat of three started at 1e200 m/s (its state overflows at the first step) under the continuous
    controller: it fails at 0.1 s, the others run on, the numbers are the generic code's, and the columns
    code ran every call."""
    scenarios = cases("step_response", sampled=False)
    scenarios[1] = dataclasses.replace(scenarios[1], initial={**scenarios[1].initial, "u": 1e200})
    fast, generic, ran = runs(scenarios, monkeypatch)
    same(fast, generic)
    assert fast.success.tolist() == [True, False, True] and fast.t_failed[1] == pytest.approx(0.1)
    assert ran and all(ran)


def test_a_per_boat_array_that_is_not_one_leaves_the_call_to_the_generic_code():
    """A shared (3,) triple in a batch of three boats looks like per-boat numbers: the check of the first
    call against the generic code finds it, and the generic code runs the derivative."""
    case = load_scenario(EXAMPLES / "step_response.toml")
    control = dataclasses.replace(case.control, sampling=10.0)
    hull = dataclasses.replace(case.boat.hull, resistance_linear=np.array([0.2, 2.0, 0.5]))
    boat = dataclasses.replace(case.boat, hull=hull)
    state0 = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0], (3, 1))
    wind = wind_velocity(5.0, np.array([-0.2, 0.0, 0.2]))
    options = dict(t_final=5.0, dt=0.1, wind=wind, controller=scenario_controller(control, None, boat,
                                                                                 case.environment))
    engine = _Engine("3dof", boat, state0, method="rk4", environment=case.environment, current=np.zeros(3),
                     delta_s=0.0, delta_r=0.0, actuators=None, sensors=None, exact=True, record_every=None,
                     mean_window=0.0, mean_columns=(), **options)
    y, hold = engine.begin(state0)
    engine.use_columns()
    code = engine.columns
    np.testing.assert_array_equal(code.derivative(0.0, y, hold), engine.derivative(0.0, y, hold))
    assert list(code._rates.functions.values()) == [False]
    shared = dataclasses.replace(boat, hull=dataclasses.replace(hull, resistance_linear=(0.2, 2.0, 0.5)))
    np.testing.assert_array_equal(simulate_batch("3dof", boat, state0, **options).final,
                                  simulate_batch("3dof", shared, state0, **options).final)


def test_one_boat_runs_without_the_columns_code():
    """One boat runs through the one-boat straight-line code (sailsim.sim.straight) instead."""
    case = load_scenario(EXAMPLES / "step_response.toml")
    state0 = np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    engine = _Engine("3dof", case.boat, state0, t_final=1.0, dt=0.1, method="rk4",
                     environment=case.environment, wind=np.array([-5.0, 0.0, 0.0]), current=np.zeros(3),
                     delta_s=0.0, delta_r=0.0, controller=scenario_controller(case.control, None, case.boat,
                                                                              case.environment),
                     actuators=None, sensors=None, exact=True, record_every=None, mean_window=0.0,
                     mean_columns=())
    engine.use_columns()
    assert "columns" not in vars(engine)


def test_a_trace_too_long_to_write_out_is_refused():
    """An array of the N boats met as a constant is traced cell by cell: past the bound, no code."""
    from sailsim.sim.straight import SymArray, TraceError, _Var

    x = SymArray(np.array([_Var("a0", "f")], dtype=object))

    def long(x):
        for _ in range(columns._MAX_OPERATIONS + 1):
            x = x * 1.5
        return x

    with pytest.raises(TraceError, match="more than 20000 operations"):
        columns.columns_code(long, ["a0"], 0, x)
    assert columns.columns_code(lambda x: x * 1.5, ["a0"], 0, x)[1]([np.ones(2)], (), 2, ())[0] == 1.5


def test_the_code_writes_into_arrays_of_its_own_only():
    """A value computed into the memory of an operand that nothing reads after it, or into its output's row:
    the inputs and the values kept for the calls to come (those of the slow input) stay as they are, each
    call's output is an array of its own, and the numbers are NumPy's."""
    from sailsim.sim.straight import NAMESPACE as xp
    from sailsim.sim.straight import _inputs

    names: list = []
    slow, fast = _inputs((1,), "f", names), _inputs((1, 2), "f", names)

    def function(h, x):
        kept = xp.sin(h) * 2.0  # reads the slow input only: computed once, kept
        q = kept * x[:, 0]  # the kept value first: the first operand that could be written over
        u = q + x[:, 1]  # into its output's row
        v = (u - x[:, 0]) * u + 1.0  # the product into the difference, the sum into its row
        return xp.stack([u, v, x[:, 1]], axis=1)

    prelude, body = columns.columns_code(function, names, 1, slow, fast, arrays=set(names))
    assert {"_add", "_multiply"} <= set(body.__code__.co_names)  # the ufuncs, into arrays
    rng = np.random.default_rng(3)
    inputs = [rng.normal(size=5) for _ in names]
    before = [a.copy() for a in inputs]
    hoisted = prelude(inputs)
    kept = [a.copy() for a in hoisted]
    first = body(inputs, hoisted, 5, ())
    second = body([a + 1.0 for a in inputs], hoisted, 5, ())
    u = np.sin(inputs[0]) * 2.0 * inputs[1] + inputs[2]
    np.testing.assert_array_equal(first, np.stack([u, (u - inputs[1]) * u + 1.0, inputs[2]], axis=1))
    assert not np.shares_memory(first, second)
    for now, then in zip([*inputs, *hoisted], [*before, *kept]):
        np.testing.assert_array_equal(now, then)


def test_the_sines_of_a_sample_serve_the_derivative_where_the_state_holds_the_same_bits():
    """The kept sine of a column comes back for the same bits only: not after the state changed in place,
    not for -0.0 where it was 0.0 (sin(-0.0) is -0.0)."""
    shared = columns._Shared()
    y = np.asfortranarray(np.zeros((4, 3)))
    kept = shared.keep(np.sin, y[:, 2])
    assert shared.recall(np.sin, y[:, 2]) is kept
    y[0, 2] = -0.0
    assert shared.recall(np.sin, y[:, 2]) is not kept
    assert np.signbit(shared.recall(np.sin, y[:, 2])[0])
    y[0, 2] = 1.0
    np.testing.assert_array_equal(shared.recall(np.sin, y[:, 2]), np.sin(y[:, 2]))
    assert shared.recall(np.sin, y.copy(order="F")[:, 2]) is not kept  # another state array


def test_a_held_command_changed_in_place_is_read_again(monkeypatch):
    """The held arguments (a sampled controller's command) are flattened once for the same object, their
    columns views of its arrays: a command changed in place gives the generic code's numbers at its new
    angles, a command of 0-d arrays (whose numbers are copied) too."""
    from sailsim.control.interface import Command

    calls = []
    call = columns._Columns.__call__

    def spy(self, *arguments):
        calls.append((self, arguments))
        return call(self, *arguments)

    scenarios = [dataclasses.replace(s, t_final=1.0) for s in cases("step_response", 2)]
    with monkeypatch.context() as patch:
        patch.setattr(columns._Columns, "__call__", spy)
        simulate_scenarios(scenarios, dt=0.1)
    rates, (t, held, _, y) = next((c, a) for c, a in calls if c.held == 1)

    def both(command):
        fast = rates(t, command, t, y)
        assert fast is not None  # the columns code ran
        np.testing.assert_array_equal(fast, rates.method(rates.loop, command, t, y))
        return fast

    for command in (Command(held.delta_s.copy(), held.delta_r.copy()),
                    Command(np.array(0.3), np.array(-0.1))):
        before = both(command)
        command.delta_r[...] = 0.2
        assert not np.array_equal(both(command), before)

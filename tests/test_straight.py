"""The straight-line code of one boat's loop (sailsim.sim.straight) computes what the generic code does."""

import dataclasses
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from sailsim.control import Command
from sailsim.io import load_scenario
from sailsim.physics.frames import namespace
from sailsim.sim import simulate
from sailsim.sim.single import Run
from sailsim.sim.straight import StraightLoop, TraceError, _Compiled, straight

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCENARIOS = ["step_response", "upwind_beat", "gusty_course", "triangle", "beam_reach"]


def numpy_run(name, **changes):
    scenario = load_scenario(EXAMPLES / f"{name}.toml")
    solver = dataclasses.replace(scenario.solver, engine="numpy")
    return dataclasses.replace(scenario, solver=solver, **changes)


def elementary(x, n):
    """Every kind of operation the kernels use, on an array ``x`` and an integer array ``n``."""
    xp = namespace(x)
    clipped = xp.clip(x, -1.0, 1.0)
    return {
        "arithmetic": (x + 1.5) * x - x / 3.0 + x**2 + x % 0.7,
        "powers": xp.stack([2.0**x, xp.abs(x) ** 1.5, x**3]),
        "roots": xp.where(x == 0.0, -0.0, xp.abs(x)) ** 0.5 + xp.where(x == 0.0, 1.0, x) ** -1,
        "functions": xp.sqrt(xp.abs(x)) + xp.sin(x) * xp.cos(x) + xp.atan2(x, 1.0 - x) + xp.asin(clipped)
        + xp.hypot(x, 2.0) + xp.copysign(1.0, x) + xp.exp(clipped) + xp.tanh(x),
        "nan_wins": xp.maximum(x, xp.where(x > 0.5, xp.nan, 0.0)) + xp.minimum(x, 0.2),
        "masks": (x > 0.0) & ~(x > 1.0) | (x == 0.25),
        "counts": xp.count_nonzero(x[:, None] >= xp.asarray([[-1.0, 0.0, 1.0]]), axis=-1) + n % 3,
        "sum": xp.sum(xp.stack([x, -x, 2.0 * x], axis=1), axis=1),
        "cast": xp.astype(x > 0.0, xp.float64) + xp.astype(n, xp.float64),
        "shapes": xp.concat([x[:, None], xp.broadcast_to(x[:1], x.shape)[:, None]], axis=1).T,
        "matmul": x[:3] @ xp.stack([x[:3], x[3:]], axis=1) + xp.stack([x[:2], x[2:4]]) @ x[4:],
        "gathers": xp.take(xp.asarray([[0.5, 1.5], [2.5, 3.5], [4.5, 5.5]]),
                           xp.clip(xp.searchsorted(xp.asarray([-1.0, 0.0, 1.0]), x, side="right") - 1, 0, 2),
                           axis=0),
        "argmax": xp.argmax(xp.stack([x, -x, x * x, xp.where(x > 2.0, xp.nan, 0.0)], axis=1), axis=-1),
        "along": xp.take_along_axis(xp.stack([x, -x], axis=1), xp.astype(x > 0, xp.int64)[:, None], axis=-1),
    }


def same(out: dict, expected: dict) -> None:
    """IEEE arithmetic gives NumPy's numbers bit for bit; the C library's elementary functions (a power
    of a float included) may differ from NumPy's by an ulp or two (NumPy's AVX-512 loops do for some 5 % of
    arguments of a power, exp or arctan2, 38 % of tanh's), BLAS's products add in their own order."""
    assert out.keys() == expected.keys()
    for name, value in expected.items():
        assert out[name].dtype == value.dtype, name
        assert out[name].shape == value.shape, name
        if name in ("functions", "powers", "matmul"):
            np.testing.assert_array_max_ulp(out[name], value, maxulp=4)
        else:
            np.testing.assert_array_equal(out[name], value, err_msg=name)


def test_the_straight_line_code_computes_the_numpy_numbers_operation_by_operation():
    x = np.array([-2.5, -0.3, 0.0, 0.25, 0.7, 3.0])
    n = np.array([1, 2, 3, 4, 5, 6])
    function = straight(elementary, x, n)
    same(function([*x.tolist(), *n.tolist()]), elementary(x, n))


def test_other_numbers_need_no_new_trace_and_give_their_own_results():
    compiled = _Compiled(lambda _, x, n: elementary(x, n))
    for seed in range(3):
        x = np.random.default_rng(seed).normal(size=6)
        n = np.arange(6) + seed
        same(compiled(None, x, n), elementary(x, n))
    assert len(compiled.cache) == 1


def test_a_value_leaving_float_arithmetic_falls_back_and_python_control_flow_does_not_trace():
    compiled = _Compiled(lambda _, x: 1.0 / x)
    assert compiled(None, np.array([2.0]))[0] == 0.5
    assert compiled(None, np.array([0.0])) is None  # NumPy's inf: the caller runs the generic code
    branching = _Compiled(lambda _, x: x if x > 0 else -x)
    assert branching(None, np.array([2.0])) is None
    with pytest.raises(TraceError):
        straight(lambda x: float(x), np.array([1.0]))
    hashed = _Compiled(lambda _, z: z * np.uint64(0xBF58476D1CE4E5B9))  # NumPy's uint64 wraps around
    assert hashed(None, np.array([3], dtype=np.uint64)) is None
    assert hashed(None, np.uint64(3)) is None
    with pytest.raises(TraceError):
        straight(lambda z: z ^ np.uint64(7), np.array([3]))


def close(a, b, message=""):
    """Equal to rounding: the elementary functions may differ by an ulp, the sums after them a little more."""
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13, err_msg=message)


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_derivative_rows_and_samples_of_every_example_are_the_generic_ones(name):
    run = Run(numpy_run(name))
    loop, fast = run.loop, run.straight
    assert isinstance(fast, StraightLoop)
    rng = np.random.default_rng(7)
    for t in (0.0, 13.3, 61.7):
        y = run.y.copy()
        y[0, :6] += rng.normal(scale=[20.0, 20.0, 1.0, 0.5, 0.2, 0.1])
        close(fast.derivative(t, y, run.hold), loop.derivative(t, y, run.hold))
        plant, angles, outputs = fast.row(t, y, run.hold)
        plant0, angles0, outputs0 = loop.row(t, y, run.hold)
        close(angles, angles0)
        assert outputs.keys() == outputs0.keys()
        for key in outputs:
            close(outputs[key], outputs0[key], key)
        y1, hold1 = fast.sample(t, y, run.hold)
        y0, hold0 = loop.sample(t, y, run.hold)
        close(y1, y0)
        close(fast.derivative(t, y1, hold1), loop.derivative(t, y0, hold0))
    assert all(entry is not False for entry in fast._rates.cache.values())
    assert fast.flows_traced  # the gusty course's wind series and tide traced with the loop


#: Seconds of each example run on both codes: past Fig. 4's step (at 50 s) and the courses' first tack
#: (at 28.5 s, the turn done by 35 s); the generic code runs 20 to 30 simulated seconds a second.
RUN_FOR = {"step_response": 60.0, "upwind_beat": 35.0, "gusty_course": 35.0, "triangle": 35.0,
           "beam_reach": 60.0}


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_run_through_the_straight_line_code_is_the_generic_run(name):
    scenario = numpy_run(name, t_final=RUN_FOR[name])
    generic = Run(scenario)
    generic.straight = generic.loop  # the loop's own methods
    generic.advance(scenario.t_final)
    expected, result = generic.result(), simulate(scenario)
    assert result.success and expected.success
    for column in expected.names:
        np.testing.assert_allclose(result[column], expected[column], rtol=1e-9, atol=1e-9, err_msg=column)


class BranchingHeading:
    """A PD heading hold with a Python ``if`` on the heading error: it cannot trace."""

    period = None

    def init(self, observation):
        return np.zeros((1, 0)), None

    def flow(self, state, t, observation):
        error = float(observation.psi[0]) - math.pi / 4
        rudder = 0.5 * error if abs(error) < 1.0 else math.copysign(0.5, error)
        return state[0], Command(-0.8, rudder + 0.5 * observation.r)


def test_a_controller_that_does_not_trace_runs_on_the_generic_code():
    scenario = numpy_run("step_response", t_final=30.0)
    result = simulate(scenario, controller=BranchingHeading())
    generic = Run(scenario, BranchingHeading())
    generic.straight = generic.loop
    generic.advance(scenario.t_final)
    np.testing.assert_array_equal(result["psi"], generic.result()["psi"])
    run = Run(scenario, BranchingHeading())
    run.advance(1.0)
    assert list(run.straight._rates.cache.values()) == [False]


def test_a_wind_that_does_not_trace_is_given_to_the_straight_line_code_at_each_call():
    """A user's wind with a Python ``if`` on the time cannot be traced with the loop: it is evaluated
    before each call and given to the straight-line code, which still runs, with the generic numbers."""
    scenario = numpy_run("step_response", t_final=20.0)

    def veering(t):
        direction = 0.02 * (t - 10.0) if t > 10.0 else 0.0
        return np.array([-5.0 * math.cos(direction), -5.0 * math.sin(direction), 0.0])

    runs = [Run(scenario) for _ in range(2)]
    for run in runs:
        run.loop.wind = veering
    fast, generic = StraightLoop(runs[0].loop), runs[1]
    runs[0].straight, generic.straight = fast, generic.loop
    y, hold = runs[0].y, runs[0].hold
    for t in (3.0, 14.7):
        close(fast.derivative(t, y, hold), generic.loop.derivative(t, y, hold))
    assert not fast.flows_traced and any(callable(code) for code in fast._rates.cache.values())
    for run in runs:
        run.advance(scenario.t_final)
    psi = generic.result()["psi"]
    np.testing.assert_allclose(runs[0].result()["psi"], psi, rtol=1e-9, atol=1e-9)
    assert psi[-1] - psi[0] > 0.5  # the run turned (Fig. 4's first turn)


def test_a_loop_longer_than_the_most_operations_runs_on_the_generic_code(monkeypatch):
    """A trace beyond ``MOST_OPERATIONS`` (here 100, the Fig. 4 derivative records some 190) is given up:
    the run is the generic one, bit for bit; under the limit the same run is traced."""
    from sailsim.sim import straight as module

    scenario = numpy_run("step_response", t_final=10.0)
    generic = Run(scenario)
    generic.straight = generic.loop
    generic.advance(scenario.t_final)
    monkeypatch.setattr(module, "_LIMIT", [100])
    run = Run(scenario)
    run.advance(scenario.t_final)
    assert list(run.straight._rates.cache.values()) == [False]
    np.testing.assert_array_equal(run.result()["psi"], generic.result()["psi"])
    monkeypatch.setattr(module, "_LIMIT", [1000])
    run = Run(scenario)
    run.advance(1.0)
    assert all(callable(f) for f in run.straight._rates.cache.values())


@pytest.mark.parametrize("sampling", [10.0, "continuous"])
def test_one_boat_of_the_batched_numpy_engine_runs_straight_with_the_batch_numbers(sampling, monkeypatch):
    """N = 1 goes through the straight-line code, N = 2 through the generic array code: the same run."""
    from sailsim.control import scenario_controller
    from sailsim.physics.frames import wind_velocity
    from sailsim.sim import simulate_batch

    evaluations = []
    derivative = StraightLoop.derivative

    def counted(self, t, y, hold):
        ran = self._rates(self._first(hold), t, y, None, None) is not None  # the straight-line code ran
        evaluations.append(ran)
        return derivative(self, t, y, hold)

    monkeypatch.setattr(StraightLoop, "derivative", counted)
    case = numpy_run("step_response")
    control = dataclasses.replace(case.control, sampling=sampling)
    controller = scenario_controller(control, None, case.boat, case.environment)
    state0 = np.array([[0.0, 0.0, math.pi / 2, 1.0, 0.0, 0.0]])
    runs = [simulate_batch("3dof", case.boat, np.repeat(state0, count, axis=0), t_final=60.0, dt=0.1,
                           wind=wind_velocity(case.wind.speed, np.full(count, case.wind.direction)),
                           controller=controller, record_every=10) for count in (1, 2)]
    assert len(evaluations) == 4 * 600 and all(evaluations)  # RK4: 4 a step, N = 1 only
    close(runs[0].states[:, 0], runs[1].states[:, 0])
    close(runs[0].delta_r[:, 0], runs[1].delta_r[:, 0])


def test_loops_that_compute_alike_share_their_straight_line_derivative():
    """A learning environment builds a loop for every action: with a discrete controller (which the
    derivative does not read) and the same boat, they share one derivative; another boat does not."""
    from sailsim.control import OpenLoop
    from sailsim.sim.core import Loop

    case = numpy_run("step_response")
    wind = np.array([-5.0, 0.0, 0.0])

    def loop(boat, controller):
        return StraightLoop(Loop("3dof", boat, case.environment, wind, np.zeros(3), controller))

    first = loop(case.boat, OpenLoop(-0.5, 0.0))
    assert loop(case.boat, OpenLoop(-0.3, 0.1))._rates is first._rates
    other = dataclasses.replace(case.boat, name="another")
    assert loop(other, OpenLoop(-0.5, 0.0))._rates is not first._rates


def test_loops_of_other_time_varying_winds_share_a_derivative_only_where_it_takes_the_wind():
    """A series traced with the loop is a table of its code: a loop of another series computes with its
    own code (its own numbers); where the wind is the code's argument (``trace_flows=False``, a learning
    environment's per-step loops) the loops share one."""
    from sailsim.control import OpenLoop
    from sailsim.environment import WindSeries
    from sailsim.sim.core import Loop

    case = numpy_run("step_response")
    times = np.array([0.0, 10.0, 20.0])
    winds = [WindSeries(times, np.array([5.0, gust, 5.0]), np.array([0.0, 0.3, 0.0])) for gust in (6.0, 8.0)]

    def loop(wind, **options):
        plain = Loop("3dof", case.boat, case.environment, wind, np.zeros(3), OpenLoop(-0.5, 0.0))
        return plain, StraightLoop(plain, **options)

    plant = np.array([[0.0, 0.0, 1.0, 1.5, 0.1, 0.0]])
    for options in ({}, {"trace_flows": False}):
        pairs = [loop(wind, **options) for wind in winds]
        derivatives = []
        for plain, fast in pairs:
            y, hold = plain.start(plant)
            derivatives.append(fast.derivative(7.0, y, hold))
            close(derivatives[-1], plain.derivative(7.0, y, hold))
        assert not np.allclose(*derivatives)  # the two winds' numbers
        assert (pairs[1][1]._rates is pairs[0][1]._rates) == bool(options)


class _Gust(NamedTuple):
    """A wind that splits itself (as a learning environment's of each period): a series, the same for
    every loop, and a gust ``(m/s)`` that grows at ``rate`` (m/s^2) from ``start`` (s), each loop's."""

    series: object
    start: float
    rate: float

    def __call__(self, t):
        from sailsim.physics.frames import wind_velocity

        speed, direction = self.series.at(t)
        return wind_velocity(speed + self.rate * namespace(t).maximum(t - self.start, 0.0), direction)

    def split(self):
        return self.series, (self.start, self.rate)

    @classmethod
    def joined(cls, series, numbers):
        return cls(series, *numbers)


class _Branching(_Gust):
    """The same wind with Python control flow on the time: it does not trace."""

    def __call__(self, t):
        return super().__call__(t) if float(np.max(t)) >= 0.0 else None


@pytest.mark.parametrize("kind", [_Gust, _Branching])
def test_a_wind_that_splits_itself_is_computed_by_the_code_from_its_numbers(kind):
    """Where the wind is not traced with the loop (``trace_flows=False``), one that splits itself is: its
    numbers are the code's inputs and its series a constant, so that loops of other numbers share one code
    and no call evaluates the wind; one that does not trace is evaluated at each call instead.  Either
    gives the generic code's derivatives."""
    from sailsim.control import OpenLoop
    from sailsim.environment import WindSeries
    from sailsim.sim.core import Loop

    case = numpy_run("step_response")
    series = WindSeries(np.array([0.0, 10.0, 20.0]), np.array([5.0, 6.0, 5.0]), np.array([0.0, 0.3, 0.0]))
    calls = []

    class Counted(kind):
        def __call__(self, t):
            calls.append(t)
            return super().__call__(t)

    plant = np.array([[0.0, 0.0, 1.0, 1.5, 0.1, 0.0]])
    controller = OpenLoop(-0.5, 0.0)
    codes, derivatives = [], []
    for start, rate in ((2.0, 0.1), (3.0, -0.2)):
        wind = Counted(series, start, rate)
        plain = Loop("3dof", case.boat, case.environment, wind, np.zeros(3), controller)
        fast = StraightLoop(plain, trace_flows=False)
        y, hold = plain.start(plant)
        for t in (1.0, 7.0, 13.5):
            calls.clear()
            derivatives.append(fast.derivative(t, y, hold))
            first = (start, t) == (2.0, 1.0)  # the call that traces
            assert len(calls) == (int(first) if kind is _Gust else 1 + first)  # the trace's, and one a call
            close(derivatives[-1], plain.derivative(t, y, hold))
        codes.append(fast._rates)
        assert (fast.numbers[0] is not None) == (kind is _Gust)
    assert codes[0] is codes[1] and not np.allclose(derivatives[1], derivatives[4])


def _foil_boats():
    from sailsim.presets import DEFAULT_BOAT
    from test_foils import STALL_BOAT, boat_of, table_foil

    return {"stall": STALL_BOAT, "naca0015": boat_of(DEFAULT_BOAT, table_foil)}


@pytest.mark.parametrize("foils", ["stall", "naca0015"])
def test_a_boat_of_other_foils_runs_straight_with_the_generic_numbers(foils):
    """The sail's trim and the rudder's inverse of a stall or table foil are look-ups (allocation): they
    trace to a short loop, which gives the generic code's derivatives, samples and run."""
    # 10 s: the turn of Fig. 4's start (the rudder saturated, then released at about 4 s) and the settling
    scenario = dataclasses.replace(numpy_run("step_response", t_final=10.0), boat=_foil_boats()[foils])
    run = Run(scenario)
    loop, fast = run.loop, run.straight
    rng = np.random.default_rng(11)
    for t in (0.0, 7.3, 17.1):
        y = run.y.copy()
        y[0, :6] += rng.normal(scale=[20.0, 20.0, 1.0, 0.5, 0.2, 0.1])
        close(fast.derivative(t, y, run.hold), loop.derivative(t, y, run.hold))
        y1, hold1 = fast.sample(t, y, run.hold)
        y0, hold0 = loop.sample(t, y, run.hold)
        close(y1, y0)
        close(fast.row(t, y1, hold1)[1], loop.row(t, y0, hold0)[1])
    assert fast._rates.cache and all(entry is not False for entry in fast._rates.cache.values())
    generic = Run(scenario)
    generic.straight = generic.loop
    generic.advance(scenario.t_final)
    expected, result = generic.result(), simulate(scenario)
    # bit for bit where NumPy's elementary functions are the C library's; where they are not (its AVX-512
    # loops) their ulps through the stall's look-ups move RK45's steps a little: seen 5e-9 m in y
    for column in expected.names:
        np.testing.assert_allclose(result[column], expected[column], rtol=1e-7, atol=1e-8, err_msg=column)

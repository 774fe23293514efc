"""The Gymnasium environments: the API checker, determinism, the vector environment against single ones, the
JAX functional form against NumPy, the action and observation mappings, the tasks' draws and rewards,
the baselines against a random policy.  Episodes are short (a few seconds of sailing) to keep this quick."""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
envs = pytest.importorskip("sailsim.envs")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from sailsim.envs import SailEnv, SailVectorEnv  # noqa: E402
from sailsim.envs.baselines import GuidancePolicy, HeadingHold, RandomPolicy, evaluate  # noqa: E402
from sailsim.envs.gym_env import draw, make_episodes  # noqa: E402
from sailsim.envs.wind import WindModel  # noqa: E402
from sailsim.io import InputError  # noqa: E402
from sailsim.params import GustyWind  # noqa: E402
from sailsim.physics.frames import wrap_angle  # noqa: E402

TASKS = ("Heading", "Waypoint", "Upwind")
#: The noisy, gusty, 4-DOF, servo-driven configuration (everything that adds state or randomness).
HARD = dict(model="4dof", wind={"model": "gusty", "speed": 5.0, "seed": 3}, actuators={"kind": "servo"},
            sensors={"rate": 10.0, "heading_std": 0.02, "yaw_rate_std": 0.01, "wind_angle_std": 0.05})
_BOUNDS = ("minimum value is -infinity", "maximum value is infinity")  # honest: positions, rates unbounded


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("options", [dict(), dict(action="heading", heading_control={"sampling": 10.0})],
                         ids=["direct", "heading"])
def test_check_env_passes(task, options):
    env = gym.make(f"sailsim/{task}-v0", episode_length=3.0, render_mode="rgb_array", **options)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # the render check once: render_frame draws alike whatever the action (the angles it reads are
        # the observation's, engine.angles), and two matplotlib frames cost 0.5 s
        check_env(env.unwrapped, skip_render_check=(task, options) != ("Heading", {}))
    others = [str(w.message) for w in caught if not any(b in str(w.message) for b in _BOUNDS)]
    assert others == []


def _run(env, seed, actions):
    observations, rewards = [env.reset(seed=seed)[0]], []
    for action in actions:
        observation, reward, *_ = env.step(action)
        observations.append(observation)
        rewards.append(reward)
    return np.array(observations), np.array(rewards)


def test_same_seed_same_episode():
    actions = np.random.default_rng(1).uniform(-1, 1, (6, 2))
    env = SailEnv("Waypoint", episode_length=10.0, **HARD)
    first, again, other = _run(env, 5, actions), _run(env, 5, actions), _run(env, 6, actions)
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    assert not np.allclose(first[0][0], other[0][0])  # another seed: another episode (wind, start, mark)


@pytest.mark.parametrize("task, options",
                         [("Heading", {}), ("Waypoint", dict(action="heading")), ("Upwind", HARD)])
def test_vector_env_equals_single_envs(task, options):
    """Boat i of the vector env (reset with seed s) runs the episodes of a single env reset with s + i,
    through two autoresets; Gymnasium's next-step autoreset: reward 0, not done, the action ignored."""
    # episodes of 3 steps, the 4th and 8th the autoresets; the equality holds at any dt and length
    count, steps, fast = 3, 8, dict(episode_length=1.5, dt=0.1)
    vector = gym.make_vec(f"sailsim/{task}-v0", num_envs=count, vectorization_mode="vector_entry_point",
                          **fast, **options)
    assert isinstance(vector, SailVectorEnv)
    singles = [SailEnv(task, **fast, **options) for _ in range(count)]
    observation, _ = vector.reset(seed=3)
    error = max(np.abs(observation[i] - env.reset(seed=3 + i)[0]).max() for i, env in enumerate(singles))
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, count, vector.single_action_space.shape[0]))
    done, resets = np.zeros(count, dtype=bool), 0
    for action in actions:
        observation, reward, terminated, truncated, _ = vector.step(action)
        for i, env in enumerate(singles):
            if done[i]:
                expected, resets = (env.reset()[0], 0.0, False, False), resets + 1
            else:
                expected = env.step(action[i])[:4]
            error = max(error, np.abs(observation[i] - expected[0]).max(), abs(reward[i] - expected[1]))
            assert (terminated[i], truncated[i]) == expected[2:]
        done = terminated | truncated
    assert resets >= count and error <= 1e-9


def test_direct_action_sets_the_angles():
    env = SailEnv("Upwind", episode_length=3.0, random_wind_direction=False)
    env.reset(seed=0)
    observation = env.step(np.array([0.5, -0.25]))[0]
    names, limits = env.episodes.names, env.episodes.boat.limits
    assert observation[names.index("delta_s")] == pytest.approx(0.5 * limits.delta_s_max, abs=1e-12)
    assert observation[names.index("delta_r")] == pytest.approx(-0.25 * limits.delta_r_max, abs=1e-12)


@pytest.mark.parametrize("sampling", ["continuous", 10.0])
def test_heading_action_is_tracked_by_the_heading_controller(sampling):
    """A constant course action: the built-in controller brings the boat to ``twd + pi a`` and holds it (the
    error within 2 deg from about 10 s on, 0.8 deg at 20 s, 0.4 deg at 30 s; 0.05 at 60 s)."""
    env = SailEnv("Upwind", episode_length=60.0, action="heading", heading_control={"sampling": sampling},
                  dt=0.1, control_period=1.0)
    observation, _ = env.reset(seed=4)
    names = env.episodes.names
    course = 0.5  # a beam reach: 90 deg off the wind
    for _ in range(20):  # 20 s: -0.80 deg (continuous), -0.83 (10 Hz)
        observation, *_ = env.step(np.array([course]))
    error = wrap_angle(observation[names.index("psi")] - observation[names.index("twd")] - math.pi * course)
    assert abs(error) < math.radians(2.0)


def test_mirrored_wind_and_actions_give_the_mirrored_run():
    """Wind from North, the start mirrored about the wind's axis and every action negated: the mirror image
    (y -> -y, psi -> -psi, the angles negated), the same windward rewards."""
    core = make_episodes("Upwind", episode_length=5.0, random_wind_direction=False)
    u = np.array([[0.0, 0.2, 0.4], [0.0, 0.8, 0.4]])  # the two tacks, the same angle off the wind
    state = core.start(u, np.array([1, 1], dtype=np.uint64))
    actions = np.random.default_rng(2).uniform(-1, 1, (10, 2))
    rewards = []
    for action in actions:
        new = core.step(state, np.stack([action, -action]))
        rewards.append(core.reward(state, new))
        state = new
    observation = core.observe(state)
    mirror = {"x": 1, "y": -1, "psi": -1, "u": 1, "v": -1, "r": -1, "awa": -1, "delta_s": -1, "delta_r": -1}
    for name, sign in mirror.items():
        column = core.names.index(name)
        assert observation[1, column] == pytest.approx(sign * observation[0, column], abs=1e-9), name
    assert np.allclose(np.array(rewards)[:, 0], np.array(rewards)[:, 1], atol=1e-9)


def test_upwind_rewards_add_up_to_the_distance_made_to_windward():
    env = SailEnv("Upwind", episode_length=5.0)
    observation, _ = env.reset(seed=8)
    names, total = env.episodes.names, 0.0
    for _ in range(10):
        observation, reward, *_ = env.step(np.array([-0.3, 0.1]))
        total += reward
    axis, x, y = (observation[names.index(n)] for n in ("axis", "x", "y"))
    assert total == pytest.approx(x * math.cos(axis) + y * math.sin(axis), abs=1e-9)
    assert observation[names.index("windward")] == pytest.approx(total, abs=1e-9)


def test_heading_targets_lie_off_the_wind_and_change_on_control_periods():
    core = make_episodes("Heading", episode_length=120.0, random_wind_direction=False)
    rng = np.random.default_rng(0)
    goal = core.task.goal(rng.random((500, core.task.draws)), np.zeros(500))
    assert np.all(np.abs(wrap_angle(goal.headings)) >= math.radians(60.0) - 1e-12)
    holds = np.diff(goal.times, axis=1)
    assert np.allclose(holds / core.period, np.round(holds / core.period)) and holds.min() >= 15.0 - 1e-9
    assert goal.times[:, -1].min() >= 120.0 - 45.0  # enough changes drawn to cover any episode


def test_gusts_are_the_gusty_models_process():
    """The episodes' gusts and shifts, carried two grid points at a time: stationary deviation ``std`` and
    correlation ``exp(-lag / tau)`` over 4,000 seeds, as the Ornstein-Uhlenbeck process of the model."""
    wind = GustyWind(speed=5.0, gust_std=1.0, gust_time_constant=10.0, shift_std=0.2,
                     shift_time_constant=30.0, grid_dt=1.0)
    model = WindModel(wind, period=0.5, duration=100.0)
    seed = np.arange(4000, dtype=np.uint64)
    gust, shift = model.initial(seed, np)
    history = [gust[:, 0]]
    for k in range(1, 61):
        previous = gust
        gust, shift = model.advance(gust, shift, seed, np.full(4000, k), np)
        if k % 2 == 0:  # a grid point every two periods: on by one point
            assert np.array_equal(gust[:, 0], previous[:, 1])
            history.append(gust[:, 0])
        else:
            assert np.array_equal(gust, previous)
    history = np.array(history)  # grid points 0..30, 1 s apart
    assert history.std(axis=1).mean() == pytest.approx(1.0, rel=0.03)
    lag = 10
    correlation = np.mean([np.corrcoef(history[i], history[i + lag])[0, 1] for i in range(0, 20)])
    assert correlation == pytest.approx(math.exp(-lag / 10.0), abs=0.03)
    assert shift[:, 1].std() == pytest.approx(0.2, rel=0.06)


@pytest.mark.parametrize("action", ["direct", "heading"])
def test_the_steps_of_one_environment_share_one_straight_line_derivative(action, monkeypatch):
    """A step builds its loop of one boat, with that period's gusty wind (a new function of the time): the
    loops share the derivative's straight-line code, which takes the wind's numbers of the period as
    inputs and computes the wind itself, so only the first step traces and no Runge-Kutta stage calls the
    wind (with heading actions, the environment's one continuous heading controller)."""
    from sailsim.envs.wind import EpisodeWind
    from sailsim.sim import batch
    from sailsim.sim import straight as module

    traces, winds, stepping = [], [], []
    trace, wind, advance = module.straight, EpisodeWind.__call__, batch._Engine.advance

    def advancing(*args):  # a Runge-Kutta step
        stepping.append(1)
        try:
            return advance(*args)
        finally:
            stepping.clear()

    monkeypatch.setattr(module, "straight", lambda *args: traces.append(1) or trace(*args))
    monkeypatch.setattr(EpisodeWind, "__call__", lambda *args: winds.extend(stepping) or wind(*args))
    monkeypatch.setattr(batch._Engine, "advance", advancing)
    env = SailEnv("Heading", action=action, episode_length=20.0, wind=GustyWind(speed=5.0, seed=3))
    env.reset(seed=1)
    env.step(env.action_space.sample())
    assert len(traces) == 1
    winds.clear()
    for _ in range(6):
        env.step(env.action_space.sample())
    assert len(traces) == 1 and not winds


def test_the_environments_of_a_sync_vector_env_each_trace_once(monkeypatch):
    """Gymnasium's SyncVectorEnv of 24 single environments: each keeps its derivative's code over its steps
    (sailsim.sim.straight.MOST_SHARED codes are kept; 16 were, and each of them traced at every step), so
    only its first step traces."""
    from sailsim.sim import straight as module

    traces = []
    trace = module.straight
    monkeypatch.setattr(module, "straight", lambda *args: traces.append(1) or trace(*args))
    count = 24
    sync = gym.make_vec("sailsim/Heading-v0", num_envs=count, vectorization_mode="sync", episode_length=5.0)
    sync.reset(seed=0)
    sync.step(np.zeros((count, 2)))
    assert len(traces) == count
    for _ in range(3):
        sync.step(np.zeros((count, 2)))
    assert len(traces) == count


@pytest.mark.parametrize(("action", "options"), [("direct", {}), ("heading", {}), ("heading", HARD)],
                         ids=["direct", "heading", "heading-hard"])
def test_the_steps_of_a_vector_environment_share_one_columns_derivative(action, options, monkeypatch):
    """N boats' steps build their loop each, with that period's gusty winds: the loops share the derivative's
    straight-line column code (sailsim.sim.columns), the winds its arguments, so only the first step traces
    it and no step runs the generic derivative, with sail and rudder actions or heading ones (the
    continuous heading controller, its reference set anew each step; with sensors, servos and heel too);
    an environment of another boat traces its own.  Both sail as on the generic code, to 1e-9."""
    import dataclasses

    from sailsim.presets import DEFAULT_BOAT
    from sailsim.sim import batch, columns, core

    traces, generic = [], []
    trace, derivative = columns.columns_code, core.Loop.derivative
    monkeypatch.setattr(columns, "columns_code", lambda *a, **k: traces.append(1) or trace(*a, **k))
    monkeypatch.setattr(core.Loop, "derivative", lambda *a: generic.append(1) or derivative(*a))
    count = 3
    sail = dataclasses.replace(DEFAULT_BOAT.sail, area=1.3 * DEFAULT_BOAT.sail.area)
    boats = (DEFAULT_BOAT, dataclasses.replace(DEFAULT_BOAT, sail=sail))

    def run(boat):
        env = SailVectorEnv("Heading", num_envs=count, action=action, episode_length=20.0, boat=boat,
                            **{"wind": GustyWind(speed=5.0, seed=3), **options})
        observations = [env.reset(seed=1)[0]]
        for actions in np.random.default_rng(2).uniform(-1, 1, (6, count, env.episodes.action_size)):
            observations.append(env.step(actions)[0])
        return np.array(observations)

    fast = run(boats[0])
    assert len(traces) == 1 and not generic
    fast = [fast, run(boats[1])]
    assert len(traces) == 2 and not generic
    monkeypatch.setattr(batch._Engine, "use_columns", lambda engine, share=False: None)
    for boat, observations in zip(boats, fast):
        assert np.abs(run(boat) - observations).max() <= 1e-9
    assert len(traces) == 2 and generic


def test_numpy_steps_leave_the_key_of_the_stored_jax_programs_alone():
    """The controller that an environment keeps for its NumPy steps holds the last action: the description
    of the episodes, part of the key of the JAX functional form's stored programs, leaves it out."""
    from sailsim.sim.programs import describe

    env = SailVectorEnv("Heading", num_envs=3, action="heading")
    before = describe(env.episodes)
    env.reset(seed=0)
    env.step(np.full((3, 1), 0.4))
    assert describe(env.episodes) == before


def test_waypoint_terminates_at_the_mark():
    """A boat sailing by the guidance reaches a close mark and the episode ends there, with the bonus.
    The mark 11.9 m off, behind the boat (bearing -145 deg) and 68 deg off the wind: it turns, then
    reaches it at step 22 (the same draw at 15 to 20 m: 19.7 m, 39 steps)."""
    env = SailEnv("Waypoint", action="heading", min_distance=10.0, max_distance=12.0, radius=5.0,
                  episode_length=100.0, dt=0.1, control_period=1.0)
    observation, _ = env.reset(seed=1)
    policy = GuidancePolicy(env.episodes.names, env.episodes.period)
    policy.reset(observation[None])
    for _ in range(200):
        observation, reward, terminated, truncated, _ = env.step(policy(observation[None])[0])
        if terminated or truncated:
            break
    assert terminated and not truncated and reward > 1.0
    assert observation[env.episodes.names.index("distance")] < 5.0


def test_render_draws_a_frame():
    env = SailEnv("Waypoint", render_mode="rgb_array", episode_length=3.0)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8 and frame.std() > 1.0


def test_bad_input_is_a_one_line_error(tmp_path):
    with pytest.raises(InputError, match="sailsim/Heading-v0: field 'model' = '5dof'"):
        SailEnv("Heading", model="5dof")
    with pytest.raises(InputError, match="field 'control_period'"):
        SailEnv("Heading", control_period=0.33)
    with pytest.raises(InputError, match="unknown option 'radius'"):
        SailEnv("Heading", radius=3.0)
    with pytest.raises(InputError, match="expected 0 < radius < min_distance"):
        SailEnv("Waypoint", radius=80.0)
    with pytest.raises(InputError, match="field 'action'"):
        SailEnv("Heading", action="tiller")
    with pytest.raises(InputError, match="missing.toml"):
        SailEnv("Heading", boat=str(tmp_path / "missing.toml"))
    env = SailEnv("Heading", episode_length=3.0)
    env.reset(seed=0)
    with pytest.raises(InputError, match="field 'action' = nan"):
        env.step(np.array([np.nan, 0.0]))


def test_baselines_beat_random_by_a_wide_margin():
    """Eight short episodes per task (RK4 at 0.25 s, acting every 1 s; the mean returns are those at 0.1 s
    to 0.2, 3 % of Upwind's): the built-in controllers score far above uniform random actions (the README's
    table has 100 full episodes)."""
    fast = dict(dt=0.25, control_period=1.0)
    # Heading's transient takes most of 30 s (the baseline's worst return then -13.9, random's best -6.8);
    # the Upwind margin at 10 s: 1.23 against -3.28 (14 standard errors; at 20 s 6.3 against -9.2, 21);
    # every Waypoint baseline boat reaches its mark within 38 s (worst return 0.76 at 40 s, random's best
    # -0.87, 11 standard errors; at 50 s 0.92 and -0.7)
    cases = {"Heading": dict(episode_length=40.0), "Upwind": dict(episode_length=10.0),
             "Waypoint": dict(episode_length=40.0, min_distance=20.0, max_distance=40.0)}
    for task, options in cases.items():
        core = make_episodes(task, **fast, **options)
        baseline = HeadingHold(core.names) if task == "Heading" else GuidancePolicy(core.names, core.period)
        good = evaluate(task, baseline, 8, seed=0, **fast, **options)
        bad = evaluate(task, RandomPolicy(), 8, seed=0, **fast, **options)
        assert good.min() > bad.max(), task  # the baseline's worst episode beats random's best
        standard_error = math.sqrt((good.var() + bad.var()) / len(good))
        assert good.mean() - bad.mean() > 5.0 * standard_error, task


jax = pytest.importorskip("jax")


@pytest.fixture(scope="module")
def functional():
    """The hard configuration's Waypoint task with heading actions over 2 s (4 steps) as pure JAX functions,
    and the jitted reset and step of 3 boats (:func:`vector_functions`: traced once for the tests here)."""
    from sailsim.envs.functional import SailFuncEnv, vector_functions

    func = SailFuncEnv("Waypoint", episode_length=2.0, action="heading", **HARD)
    return (func, *vector_functions(func, 3))


@pytest.mark.xdist_group("functional")  # one worker: the fixture's programs compiled once
def test_functional_env_is_the_numpy_env_traced(functional):
    """Given the same draws, the JAX functional form steps the episodes of the NumPy core to 1e-9, noise,
    gusts, servo and 4-DOF included, jitted and vmapped (through the vector step), to the truncation."""
    from sailsim.envs.functional import VectorState

    func, _, step = functional
    core = func.episodes
    rng = np.random.default_rng(0)
    draws = [draw(rng, core.draws) for _ in range(3)]
    u, seed = np.array([d[0] for d in draws]), np.array([d[1] for d in draws], dtype=np.uint64)
    numpy_state = core.start(u, seed)
    jnp = jax.numpy
    state = jax.jit(jax.vmap(lambda a, b: core.start(a[None], b[None])))(jnp.asarray(u), jnp.asarray(seed))
    # committed to the device, as the step's own outputs are: the step of every call, and of the next test,
    # is one compiled program (XLA compiles another for arrays not committed: 2.7 s here)
    state = jax.device_put(VectorState(state, jnp.zeros(3, dtype=bool)), jax.devices()[0])
    key = jax.random.PRNGKey(0)
    error = 0.0
    for _ in range(4):
        action = rng.uniform(-1, 1, (3, 1))
        new_numpy = core.step(numpy_state, action)
        state, observation, reward, terminated, truncated = step(state, action, key)
        error = max(error, np.abs(np.asarray(observation) - core.observe(new_numpy)).max(),
                    np.abs(np.asarray(reward) - core.reward(numpy_state, new_numpy)).max())
        numpy_state = new_numpy
        assert np.array_equal(truncated, core.truncated(numpy_state))
    assert error <= 1e-9 and np.all(np.asarray(truncated)) and not np.any(np.asarray(terminated))


@pytest.mark.xdist_group("functional")
def test_functional_vector_autoresets_on_the_next_step(functional, monkeypatch):
    """vector_functions: Gymnasium's next-step autoreset.  Gymnasium's FunctionalJaxEnv runs the FuncEnv
    (``transform(jax.jit)``), twice: the second environment (no program in memory, as in a new process)
    loads every function's program from the default store (whatever the first found there: it stores what
    it does not find), traces only the calls into them, and gives the same observations, reward and flags
    bit for bit."""
    from gymnasium.envs.functional_jax_env import FunctionalJaxEnv

    from sailsim.envs.functional import SailFuncEnv
    from sailsim.sim.programs import cache_directory
    from test_programs import traces

    func, reset, step = functional
    key = jax.random.PRNGKey(0)
    state, observation = reset(key)
    action = np.zeros((3, 1))
    for _ in range(3):
        state, _, reward, terminated, truncated = step(state, action, key)
        assert not np.any(np.asarray(truncated))
    state, _, reward, terminated, truncated = step(state, action, key)
    assert np.all(np.asarray(truncated)) and not np.any(np.asarray(terminated))
    state, observation, reward, terminated, truncated = step(state, action, key)  # all start anew
    assert np.all(np.asarray(reward) == 0.0) and not np.any(np.asarray(truncated) | np.asarray(terminated))
    assert np.allclose(np.asarray(observation)[:, func.episodes.names.index("time_left")], 1.0)
    monkeypatch.setenv("SAILSIM_PROGRAMS", os.path.join(cache_directory(), "programs"))

    def reset_and_step():
        single = SailFuncEnv("Heading", episode_length=1.0)
        single.transform(jax.jit)
        env = FunctionalJaxEnv(single)
        with traces() as names:
            observation, _ = env.reset(seed=0)
            stepped = env.step(jax.numpy.array([0.3, -0.1]))[:4]
        assert env.observation_space.contains(np.asarray(observation)) and np.isfinite(stepped[1])
        return [np.asarray(value) for value in (observation, *stepped)], names

    first, _ = reset_and_step()
    again, traced = reset_and_step()
    # initial, observation and state_info at the reset; transition, reward and terminal at the step (the
    # observation's program is the reset's)
    assert traced == ["call"] * 6, traced
    for a, b in zip(first, again):
        assert a.dtype == b.dtype and np.array_equal(a, b)


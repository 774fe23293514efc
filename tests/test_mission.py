"""Missions: wind and current models, the guidance (beat, tack, run, gybe, recovery), and their files."""

from __future__ import annotations

import math
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_one_line_input_error
from sailsim.analysis.mission import mission_summary
from sailsim.cli import main
from sailsim.control import Observation
from sailsim.control.guidance import BEAT, RECOVER, GuidanceState, guide
from sailsim.environment import current_model, ornstein_uhlenbeck, wind_series
from sailsim.io import InputError, load_scenario, scenario_from_dict, scenario_to_toml
from sailsim.params import GustyWind, ScheduledWind, TidalCurrent
from sailsim.physics.frames import wrap_angle
from sailsim.sim import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
WIND_FROM_NORTH = {"speed": 5.0, "direction": 0.0}


def mission_scenario(waypoints, t_final, wind=WIND_FROM_NORTH, initial=None, **mission):
    return scenario_from_dict({"boat": {"preset": "default"}, "t_final": t_final, "wind": dict(wind),
                               "initial": initial or {"psi": 0.8, "u": 1.0},
                               "mission": {"waypoints": waypoints, **mission}})


def off_wind(result):
    """Heading from the true wind at the boat, wrapped (rad)."""
    return wrap_angle(result["psi"] - result["twd"])


def longest_run(flags, dt):
    """Longest time (s) of consecutive true ``flags`` sampled every ``dt``."""
    best = run = 0
    for flag in flags:
        run = run + 1 if flag else 0
        best = max(best, run)
    return best * dt


# ------------------------------------------------------------------------------------------ guidance


def test_upwind_mark_is_reached_by_tacking_and_never_pinched():
    s = mission_scenario([[100.0, 0.0]], 260.0, corridor=15.0)
    result = simulate(s)
    summary = mission_summary(result)
    (t_mark,) = summary.mark_times
    assert result.success and summary.completed and t_mark < 250.0
    tacks = summary.tacks[summary.tacks < t_mark]
    assert len(tacks) >= 3  # a beat, not a straight line
    assert np.diff(tacks).min() > 20.0  # no chatter: each leg crosses the corridor
    no_go = s.mission.no_go
    beating = result["mode"] == BEAT
    # the reference never points into the zone, and the boat is there only while it tacks (about 6 s)
    assert np.all(np.abs(wrap_angle(result["psi_ref"] - result["twd"])) >= no_go - 1e-9)
    assert longest_run(np.abs(off_wind(result)) < no_go - 0.05, s.output_dt) <= 8.0
    assert beating[result.t < t_mark].mean() > 0.9


@pytest.fixture(scope="module")
def triangles():
    """The triangle sailed counter-clockwise (wing mark West) and clockwise, from mirrored starts (scipy:
    two runs cost less than one batch of two on the RK4 engine, whose missions
    tests/test_controller_interface.py checks against scipy); 220 s: the last mark is reached at 204 s."""
    signs = (1, -1)
    cases = [mission_scenario([[60.0, 0.0], [30.0, sign * 60.0], [0.0, 0.0]], 220.0,
                              initial={"psi": sign * 0.8, "u": 1.0}, corridor=15.0) for sign in signs]
    return dict(zip(signs, map(simulate, cases)))


@pytest.mark.parametrize("sign", [1, -1], ids=["counter-clockwise", "clockwise"])
def test_triangle_is_completed_in_both_directions(triangles, sign):
    result = triangles[sign]
    summary = mission_summary(result)
    assert result.success and summary.completed and np.all(np.diff(summary.mark_times) > 0)
    assert len(summary.gybes) == 1 and summary.distance > 180.0  # a gybe at the wing mark; legs of 60 m
    assert result["waypoint"][-1] == 3 and result["mode"][-1] == 4  # done: holding its heading


def test_triangle_the_other_way_round_is_the_mirror_image(triangles):
    """Wind from North: the course mirrored about the North axis, from the mirrored start, is the
    mirrored track (the guidance has no side preference)."""
    a, b = triangles[1], triangles[-1]
    assert np.allclose(a["x"], b["x"], atol=1e-3) and np.allclose(a["y"], -b["y"], atol=1e-3)
    assert np.array_equal(a["waypoint"], b["waypoint"]) and np.array_equal(a["mode"], b["mode"])


def test_boat_left_head_to_wind_recovers():
    s = mission_scenario([[60.0, 60.0]], 150.0, initial={"psi": 0.0, "u": 0.0})
    result = simulate(s)
    recovering = result["mode"] == RECOVER
    assert recovering.any() and not recovering[-1]
    first = np.argmax(recovering)
    assert 4.0 <= result.t[first] <= 6.5  # after stall_time in irons
    assert np.all(result["c_hat"][recovering] == 0.0)  # the estimate does not wind up meanwhile
    assert mission_summary(result).completed


def test_tacks_only_after_crossing_the_corridor():
    """The pure guidance step: on starboard tack (side +1) the boat keeps its tack across the whole band
    and tacks beyond it; back inside it keeps the new tack (hysteresis)."""
    mission = mission_scenario([[100.0, 0.0]], 10.0, corridor=20.0).mission
    state = GuidanceState(
        np.array([0]),
        np.array([BEAT]),
        np.array([1.0]),
        np.zeros(1),
        np.array([mission.no_go]),
        np.zeros((1, 2)),
    )

    def at(west, state):  # the boat `west` of the wind axis through the mark, 50 m below it, at 1 m/s
        values = dict(t=0.0, x=50.0, y=west, psi=state.psi_ref[0], phi=0.0, theta=0.0, u=1.0, v=0.0, r=0.0,
                      stw=1.0, sog=1.0, cog=state.psi_ref[0], aws=5.0, awa=0.0, tws=5.0, twd=0.0)
        return guide(mission, state, Observation(**{k: np.array([float(v)]) for k, v in values.items()}), 0.5)

    for west in np.linspace(-19.0, 19.9, 40):
        assert at(west, state).side == 1
    tacked = at(20.0, state)
    assert (tacked.side, tacked.mode) == (-1, BEAT) and tacked.psi_ref == pytest.approx(-mission.no_go)
    for west in np.linspace(19.9, -19.9, 40):
        assert at(west, tacked).side == -1


def test_station_keeping_stays_near_the_mark():
    result = simulate(mission_scenario([[30.0, -30.0]], 300.0, station_keeping=True, radius=15.0))
    late = result.t > 100.0
    distance = np.hypot(result["x"] - 30.0, result["y"] + 30.0)
    assert np.all(result["waypoint"] == 0) and distance[late].max() < 40.0


def test_line_following_holds_the_leg_in_a_cross_current():
    """A beam reach West from the start to a mark 150 m away, with 0.3 m/s of current to the North:
    heading for the mark, the boat is swept North of the leg (a pursuit curve); following the leg by
    line of sight (lookahead 10 m) it stays close to it.  The mark is reached at 82-83 s."""
    cases = [
        scenario_from_dict(
            {
                "boat": {"preset": "default"},
                "t_final": 100.0,
                "wind": WIND_FROM_NORTH,
                "current": {"velocity": [0.3, 0.0]},
                "initial": {"psi": math.pi / 2, "u": 1.5},
                "mission": {"waypoints": [[0.0, 150.0]], "lookahead": lookahead},
            }
        )
        for lookahead in (0.0, 10.0)
    ]
    cross_track = []
    for result in map(simulate, cases):
        assert result["waypoint"][-1] == 1
        cross_track.append(np.abs(result["x"][result["waypoint"] == 0]).max())
    pursuit, line = cross_track
    assert line < 3.0 and pursuit > 3.0 * line


# ------------------------------------------------------------------------------------- wind, current


def test_same_seed_same_gusty_run_other_seed_another():
    """30 s: three gust correlation times (10 s); seed 3's gusts and shifts past 4 times the bounds."""
    def run(seed):
        wind = {"model": "gusty", **WIND_FROM_NORTH, "seed": seed}
        return simulate(mission_scenario([[100.0, 0.0]], 30.0, wind=wind))

    a, b, c = run(3), run(3), run(4)
    assert all(np.array_equal(a[name], b[name]) for name in a.names)
    assert not np.allclose(a["tws"], c["tws"]) and not np.allclose(a["x"], c["x"])
    assert np.std(a["tws"]) > 0.2 and np.std(a["twd"]) > 0.01


def test_ornstein_uhlenbeck_has_the_stated_statistics():
    x = ornstein_uhlenbeck(np.random.default_rng(1), (4000,), 60, 2.0, 1.5, 10.0)
    assert np.allclose(x.std(axis=0), 1.5, rtol=0.06)  # stationary from the first sample
    lag = np.mean(x[:, 5:] * x[:, :-5]) / 1.5**2
    assert abs(lag - math.exp(-10.0 / 10.0)) < 0.03  # correlation exp(-|s| / tau), here s = 5 dt


def test_gusty_series_does_not_depend_on_the_run_length_and_is_per_boat():
    wind = GustyWind(speed=5.0, seed=11)
    short, long = wind_series(wind, 50.0), wind_series(wind, 500.0)
    assert np.array_equal(short.speed, long.speed[:short.speed.size])
    assert np.array_equal(short.direction, long.direction[:short.direction.size])
    batch = wind_series(wind, 50.0, count=3)
    assert batch(12.3).shape == (3, 3) and not np.allclose(batch.speed[0], batch.speed[1])


def test_wind_and_current_for_many_boats_and_for_jax():
    """A batched series gives each boat its own row's wind; the same code runs under ``jax.jit``."""
    from sailsim.environment import SinusoidalCurrent, WindSeries

    batch = wind_series(GustyWind(speed=5.0, seed=2), 60.0, count=3)
    one = WindSeries(batch.times, batch.speed[1], batch.direction[1])
    assert np.allclose(batch(17.25)[1], one(17.25)) and np.allclose(one(np.array([17.25]))[0], one(17.25))
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy
    on_device = WindSeries(*(jnp.asarray(a) for a in batch))
    assert np.allclose(jax.jit(lambda t: on_device(t))(17.25), batch(17.25), rtol=1e-12)
    tide = current_model(TidalCurrent(amplitude=(0.1, 0.2), period=50.0))
    traced = SinusoidalCurrent(
        jnp.asarray(tide.velocity), jnp.asarray(tide.amplitude), tide.omega, tide.phase
    )
    assert np.allclose(jax.jit(lambda t: traced(t))(3.0), tide(3.0), rtol=1e-12)


def test_scheduled_wind_and_tidal_current_are_what_they_say():
    wind = wind_series(ScheduledWind(speed=4.0, direction=0.0, times=(10.0, 20.0), speeds=(6.0, 6.0),
                                     directions=(0.5, 0.5)), 100.0)
    assert np.allclose([wind.at(t) for t in (0.0, 5.0, 10.0, 15.0, 50.0)],
                       [(4.0, 0.0), (5.0, 0.25), (6.0, 0.5), (6.0, 0.5), (6.0, 0.5)])
    assert np.allclose(wind(np.array([15.0])), [[-6.0 * math.cos(0.5), -6.0 * math.sin(0.5), 0.0]])
    tide = current_model(TidalCurrent(velocity=(0.1, 0.0), amplitude=(0.0, 0.2), period=40.0, phase=0.0))
    assert np.allclose(
        tide(np.array([0.0, 10.0, 30.0])), [[0.1, 0.0, 0.0], [0.1, 0.2, 0.0], [0.1, -0.2, 0.0]]
    )


def test_the_trajectory_carries_the_wind_at_the_boat():
    wind = {"model": "schedule", **WIND_FROM_NORTH, "times": [20.0], "speeds": [7.0], "directions": [0.3]}
    result = simulate(mission_scenario([[100.0, 0.0]], 30.0, wind=wind))
    late = result.t >= 20.0
    assert np.allclose(result["tws"][late], 7.0) and np.allclose(result["twd"][late], 0.3)
    assert np.allclose(result["tws"][result.t <= 10.0], 5.0 + 0.1 * result.t[result.t <= 10.0])


# ---------------------------------------------------------------------------------------------- files


def test_mission_scenario_round_trips_exactly():
    s = scenario_from_dict({
        "boat": {"preset": "default"}, "model": "4dof",
        "wind": {"model": "gusty", "speed": 6.0, "direction": 0.3, "seed": 12, "shift_std": 0.1},
        "current": {"model": "tidal", "amplitude": [0.1, -0.05], "period": 3600.0, "phase": 1.0},
        "control": {"sampling": 10.0, "k4": 0.1},
        "mission": {"waypoints": [[100.0, 0.0], [50, -30.5]], "radius": 3.0, "station_keeping": True,
                    "lookahead": 8.0},
    })
    assert (
        s.control.mode == "heading"
        and s.control.reference is None
        and s.mission.waypoints[1] == (50.0, -30.5)
    )
    text = scenario_to_toml(s)
    assert scenario_from_dict(tomllib.loads(text)) == s
    assert "station_keeping = true" in text and "seed = 12" in text


BAD_MISSIONS = {
    "waypoint not a pair": (
        {"waypoints": [[10.0, 0.0], [5.0]]},
        ["field 'mission.waypoints[1]' = [5.0]", "an array of 2 numbers", "(m)"],
    ),
    "waypoint of a string": ({"waypoints": [[10.0, "x"]]}, ["field 'mission.waypoints[0][1]' = 'x'", "(m)"]),
    "waypoints flat": ({"waypoints": [10.0, 0.0]}, ["field 'mission.waypoints[0]' = 10.0", "2 numbers"]),
    "no waypoint": ({"waypoints": []}, ["field 'mission.waypoints' = []", "non-empty"]),
    "no waypoints key": ({"radius": 3.0}, ["field 'mission.waypoints' = missing", "arrays, each"]),
    "zero radius": ({"waypoints": [[10.0, 0.0]], "radius": 0.0}, ["field 'mission.radius' = 0.0", "> 0 (m)"]),
    "negative radius": (
        {"waypoints": [[10.0, 0.0]], "radius": -2},
        ["field 'mission.radius' = -2", "> 0 (m)"],
    ),
    "no-go too wide": ({"waypoints": [[10.0, 0.0]], "no_go": 2.0}, ["mission.no_go", "(0, pi/2) (rad)"]),
    "bool as number": (
        {"waypoints": [[10.0, 0.0]], "station_keeping": 1},
        ["mission.station_keeping", "true or false"],
    ),
    "unknown key": (
        {"waypoints": [[10.0, 0.0]], "radious": 1.0},
        ["unknown key 'mission.radious'", "radius"],
    ),
}


@pytest.mark.parametrize("mission, parts", BAD_MISSIONS.values(), ids=BAD_MISSIONS.keys())
def test_bad_mission_input_gives_the_one_line_error_and_exit_2(tmp_path, capsys, mission, parts):
    lines = ['[boat]\npreset = "default"\n[mission]'] + [f"{k} = {_toml(v)}" for k, v in mission.items()]
    path = tmp_path / "mission.toml"
    path.write_text("\n".join(lines) + "\n")
    assert_one_line_input_error(path, parts, tmp_path, capsys)


BAD_OTHERS = {
    "mission with open loop": (
        {"control": {"mode": "open_loop"}},
        ["field 'control.mode' = 'open_loop'", "'heading'"],
    ),
    "mission with a reference": (
        {"control": {"mode": "heading", "reference": {"times": [0.0], "headings": [1.0]}}},
        ["control.reference", "guidance"],
    ),
    "bad wind model": (
        {"wind": {"model": "storm"}},
        ["field 'wind.model' = 'storm'", "'constant', 'gusty', 'schedule'"],
    ),
    "gust key on constant wind": (
        {"wind": {"gust_std": 1.0}},
        ["unknown key 'wind.gust_std'", "model, speed"],
    ),
    "seed not an integer": (
        {"wind": {"model": "gusty", "seed": 1.5}},
        ["field 'wind.seed' = 1.5", "an integer"],
    ),
    "schedule not increasing": (
        {"wind": {"model": "schedule", "times": [5.0, 5.0], "speeds": [1.0, 2.0], "directions": [0.0, 0.0]}},
        ["wind.times", "strictly increasing"],
    ),
    "schedule lengths": (
        {"wind": {"model": "schedule", "times": [5.0], "speeds": [1.0, 2.0], "directions": [0.0]}},
        ["field 'wind.speeds' = [1.0, 2.0]", "1 speeds, one per time of wind.times (m/s)"],
    ),
    "tidal period": (
        {"current": {"model": "tidal", "period": 0.0}},
        ["field 'current.period' = 0.0", "> 0 (s)"],
    ),
}


@pytest.mark.parametrize("tables, parts", BAD_OTHERS.values(), ids=BAD_OTHERS.keys())
def test_bad_wind_current_and_control_with_a_mission(tables, parts):
    with pytest.raises(InputError) as info:
        scenario_from_dict({"boat": {"preset": "default"}, "mission": {"waypoints": [[10.0, 0.0]]}, **tables})
    for part in parts:
        assert part in str(info.value)


def _toml(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def test_scenario_without_mission_keeps_its_wind_and_current_defaults():
    s = scenario_from_dict({"boat": {"preset": "default"}})
    assert (s.wind.model, s.current.model, s.mission) == ("constant", "constant", None)


# ------------------------------------------------------------------------------------------- pictures


def test_mission_examples_load_and_the_cli_draws_and_animates(tmp_path):
    from PIL import Image

    for name in ("upwind_beat", "triangle", "gusty_course"):
        assert load_scenario(EXAMPLES / f"{name}.toml").mission is not None
    text = (EXAMPLES / "triangle.toml").read_text().replace("t_final = 330.0", "t_final = 5.0")
    path = tmp_path / "short.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--plot", "--animate", "gif"]) == 0
    assert Image.open(out / "track.png").size[0] > 600
    gif = Image.open(out / "animation.gif")
    assert gif.n_frames > 1 and gif.size[0] > 400


def test_animation_frames_and_formats(tmp_path):
    from sailsim.animate import animate, writer_for

    result = simulate(mission_scenario([[60.0, 0.0]], 20.0))
    assert animate(result, tmp_path / "a.gif", max_frames=4).stat().st_size > 1000
    from PIL import Image

    assert Image.open(tmp_path / "a.gif").n_frames == 4
    with pytest.raises(ValueError, match="gif"):
        writer_for(tmp_path / "a.avi", 10.0)
    if shutil.which("ffmpeg") is None:
        with pytest.raises(RuntimeError, match="ffmpeg"):
            writer_for(tmp_path / "a.mp4", 10.0)

"""Many scenarios in one batched run: :func:`simulate_scenarios`.

N :class:`sailsim.scenario.Scenario` s that differ only in numbers (boat, environment, wind, current,
initial state, gains, references, held angles, actuator constants) become one call of the batched
engine (:func:`sailsim.sim.batch.simulate_batch`, or its JAX twin): every field that differs between
them is stacked into a per-boat array (:func:`sailsim.sim.batch.stack_dataclasses`).  What must be
shared is :func:`batch_key`; what the engine cannot run at all is :func:`unbatchable`.

Time-varying wind and current run batched too: each scenario's :func:`sailsim.environment.wind_series`
(its own seed or schedule) is resampled onto the union of all their time grids, which reproduces every
piecewise linear series exactly, and stacked into one :class:`sailsim.environment.WindSeries` ``(N, K)``;
the currents become one :class:`sailsim.environment.SinusoidalCurrent` with per-boat constants.  The
engine evaluates both at every Runge-Kutta stage time.

The engine takes fixed RK4 steps ``dt`` and keeps only summaries, so each scenario's ``[solver]`` and
``output_dt`` are not used.  The controller is the scenarios' own (:func:`sailsim.control.scenario_controller`
of their stacked settings, missions included), the same as the single-boat path's: sampled ones at their
rate, the continuous heading controller integrated with the plant.
"""

from __future__ import annotations

import numpy as np

from ..control import scenario_controller
from ..environment import SinusoidalCurrent, WindSeries, current_model, wind_series
from ..io import as_scenario
from ..models import get_model
from ..physics.frames import wind_velocity
from ..presets import complete_six_dof
from .batch import BatchResult, simulate_batch, stack_boats, stack_dataclasses
from .batch import _multiple as _steps

__all__ = ["BACKENDS", "unbatchable", "batched_wind", "batched_current", "batch_key", "simulate_scenarios"]

#: ``backend`` -> the engine that runs the batch.
BACKENDS = ("numpy", "jax")


def _multiple(value: float, dt: float) -> bool:
    """Whether ``value`` (s) is a positive multiple of ``dt`` (s), as the engine checks it."""
    try:
        _steps(value, dt, "")
    except ValueError:
        return False
    return True


def unbatchable(scenario, dt: float) -> str | None:
    """Why the batched engine with step ``dt`` (s) cannot run ``scenario``, or None when it can."""
    if not _multiple(scenario.t_final, dt):
        return f"t_final = {scenario.t_final!r} s is not a multiple of dt = {dt!r} s"
    period = scenario_controller(scenario.control, scenario.mission, scenario.boat,
                                 scenario.environment).period
    if period is not None and not _multiple(period, dt):
        return f"the controller's period {period:.6g} s is not a multiple of dt = {dt!r} s"
    if scenario.sensors is not None and not _multiple(1.0 / scenario.sensors.rate, dt):
        return f"the sensors' period 1 / {scenario.sensors.rate!r} Hz is not a multiple of dt = {dt!r} s"
    return None


def batched_wind(winds, t_final: float):
    """One wind for N ``[wind]`` models on ``[0, t_final]`` (s): the inertial array ``(N, 3)`` when all are
    constant, else a :class:`WindSeries` ``(N, K)`` on the union of their grids (exact: between two
    points of the union every series is linear)."""
    winds = list(winds)
    if all(w.model == "constant" for w in winds):
        return wind_velocity(np.array([w.speed for w in winds]), np.array([w.direction for w in winds]))
    series = [wind_series(w, t_final) for w in winds]
    times = np.unique(np.concatenate([s.times for s in series]))
    return WindSeries(times, *(np.stack([np.interp(times, s.times, getattr(s, name)) for s in series])
                               for name in ("speed", "direction")))


def batched_current(currents):
    """One current for N ``[current]`` models: the inertial array ``(N, 3)`` when all are constant, else a
    :class:`SinusoidalCurrent` with ``(N, 3)`` velocities and amplitudes, ``(N,)`` pulsations and phases."""
    models = _each_once(current_model, currents)
    velocity = np.stack([m.velocity for m in models])
    if all(c.model == "constant" for c in currents):
        return velocity
    return SinusoidalCurrent(velocity, np.stack([m.amplitude for m in models]),
                             np.array([m.omega for m in models]), np.array([m.phase for m in models]))


def _each_once(function, *arguments) -> list:
    """``[function(*items) for items in zip(*arguments)]`` with ``function`` (pure) called once for each
    tuple of the same objects (the scenarios of a sweep share what it does not sweep)."""
    done: dict = {}
    out = []
    for items in zip(*arguments):
        key = tuple(map(id, items))  # the objects held by ``arguments``: their ids stay theirs
        if key not in done:
            done[key] = function(*items)
        out.append(done[key])
    return out


def batch_key(scenario) -> tuple:
    """What scenarios run in one batch must share: model, force mode, actuator kind, duration, the shape of
    their controller (mode, sampling, sail rule kind, the reference's length, or the mission's number of
    marks and rate), of their sensors (none, or their rate) and of their foils (each one's coefficient
    model and its table's length).  Equal keys: one batch."""
    control, mission, sensors = scenario.control, scenario.mission, scenario.sensors
    heading = control.mode == "heading"
    foils = (scenario.boat.sail, scenario.boat.rudder, scenario.boat.keel)
    return (scenario.model, scenario.forces, scenario.actuators.kind, scenario.t_final, control.mode,
            heading and control.sampling, heading and control.sail == "optimal",
            heading and mission is None and len(control.reference.times),
            None if mission is None else (len(mission.waypoints), mission.rate),
            None if sensors is None else sensors.rate,
            tuple((foil.model, len(foil.table_alpha or ())) for foil in foils))


def simulate_scenarios(scenarios, *, dt: float = 0.05, backend: str = "numpy", mean_columns=("speed",),
                       mean_window: float | None = None, record_every: int | None = None,
                       check: bool = True) -> BatchResult:
    """Run the N ``scenarios`` (of one :func:`batch_key`, none :func:`unbatchable`) as one batch.

    ``dt``: the fixed RK4 step (s); ``backend``: ``"numpy"`` or ``"jax"``
    (:func:`sailsim.sim.jax_backend.simulate_batch_jax`); ``mean_columns`` (see
    :func:`sailsim.sim.simulate_batch`) averaged over the last ``mean_window`` seconds (default: the
    last quarter of ``t_final``, rounded to whole steps); ``record_every``: keep every k-th step as
    history (None: summaries only).  Returns the :class:`BatchResult`, boat ``i`` the scenario ``i``
    (:meth:`BatchResult.trajectory` gives its recorded rows as a :class:`sailsim.sim.Result`).  Each
    scenario is checked as a file is (:func:`sailsim.io.as_scenario`) unless ``check`` is False (scenarios
    that the loader made).
    """
    scenarios = ([as_scenario(s, f"scenario {i}") for i, s in enumerate(scenarios)] if check
                 else list(scenarios))
    first = scenarios[0]
    key = batch_key(first)
    for scenario in scenarios:
        reason = unbatchable(scenario, dt)
        if reason:
            raise ValueError(f"the batched engine cannot run a scenario with {reason}")
        if batch_key(scenario) != key:
            raise ValueError(f"scenarios of different batch keys {key} and {batch_key(scenario)}")
    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    model = get_model(first.model)
    # servo angles start from [initial], centred where not given (as in sim.simulate)
    names = model.state_names + (("delta_s", "delta_r") if first.actuators.kind == "servo" else ())
    state0 = np.array([[s.initial.get(name, 0.0) for name in names] for s in scenarios])
    boat = stack_boats(_each_once(complete_six_dof, [s.boat for s in scenarios],
                                  [s.environment for s in scenarios]))
    environment, actuators, control, mission, sensors = (
        stack_dataclasses([getattr(s, name) for s in scenarios]) if getattr(first, name) is not None else None
        for name in ("environment", "actuators", "control", "mission", "sensors"))
    wind = batched_wind([s.wind for s in scenarios], first.t_final)
    current = batched_current([s.current for s in scenarios])
    if mean_window is None:
        mean_window = dt * max(1, round(first.t_final / 4.0 / dt))
    if backend == "jax":
        from .jax_backend import simulate_batch_jax as run
    else:
        run = simulate_batch
    return run(model, boat, state0, t_final=first.t_final, dt=dt, environment=environment, wind=wind,
               current=current, controller=scenario_controller(control, mission, boat, environment),
               actuators=actuators, sensors=sensors, exact=first.forces == "exact", mean_window=mean_window,
               mean_columns=mean_columns, record_every=record_every)

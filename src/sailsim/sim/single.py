"""One boat with a scipy integrator: :func:`simulate`.

The integrated state is ``[plant states, actuator angles (servo only), controller states]``.  The
integration runs segment by segment between the controller's sample instants and breakpoints, so a
step never crosses a discontinuity of the commands (the paper's variable-step setting, section 5).
Wind and current are the scenario's models as continuous functions of time (:mod:`sailsim.environment`).
"""

from __future__ import annotations

import numpy as np
import scipy.integrate

from ..control import make_controller
from ..environment import current_model, wind_series
from ..models import Inputs, get_model
from ..models.actuators import saturate, servo_rate
from ..presets import complete_six_dof
from ..scenario import SOLVER_METHODS
from .diagnostics import diagnostics
from .result import Result

__all__ = ["simulate", "output_times", "initial_plant_state"]

_SOLVERS = {name: getattr(scipy.integrate, name) for name in SOLVER_METHODS}


def output_times(t_final: float, output_dt: float) -> np.ndarray:
    """``0, dt, 2 dt, ...`` up to ``t_final`` (s); ``t_final`` itself when it is a multiple of ``dt``."""
    count = int(np.floor(t_final / output_dt * (1.0 + 1e-12)))
    return output_dt * np.arange(count + 1)


def initial_plant_state(model, initial: dict) -> np.ndarray:
    """The model's initial state from ``[initial]`` by column name, zero where missing."""
    return np.array([float(initial.get(name, 0.0)) for name in model.state_names])


def simulate(scenario) -> Result:
    """Simulate ``scenario`` (a :class:`sailsim.scenario.Scenario`) and return its :class:`Result`.

    Never raises on a solver failure: the result then has ``success = False``, a message saying why,
    and the rows computed before the failure.
    """
    model = get_model(scenario.model)
    environment = scenario.environment
    boat = complete_six_dof(scenario.boat, environment)
    limits, actuators = boat.limits, scenario.actuators
    exact = scenario.forces == "exact"
    wind, current = wind_series(scenario.wind, scenario.t_final), current_model(scenario.current)  # functions of t
    controller = make_controller(scenario, wind, current)
    servo = actuators.kind == "servo"

    n_plant = len(model.state_names)
    n_act = 2 if servo else 0
    plant0 = initial_plant_state(model, scenario.initial)
    ctrl0, memory = controller.initial(plant0)
    cell = {"memory": memory}

    def commanded(t, plant, ctrl):
        delta_s, delta_r = controller.commands(t, plant, ctrl, cell["memory"])
        return saturate(delta_s, limits.delta_s_max), saturate(delta_r, limits.delta_r_max)

    def angles(t, y):
        """Actual sail and rudder angles and rates at ``(t, y)``."""
        plant, ctrl = y[:n_plant], y[n_plant + n_act:]
        cmd_s, cmd_r = commanded(t, plant, ctrl)
        if not servo:
            return cmd_s, cmd_r, 0.0, 0.0
        delta_s, delta_r = y[n_plant], y[n_plant + 1]
        return (delta_s, delta_r,
                servo_rate(delta_s, cmd_s, actuators.sail_time_constant, actuators.sail_rate_max),
                servo_rate(delta_r, cmd_r, actuators.rudder_time_constant, actuators.rudder_rate_max))

    def fun(t, y):
        plant, ctrl = y[:n_plant], y[n_plant + n_act:]
        delta_s, delta_r, rate_s, rate_r = angles(t, y)
        plant_dot = model.rhs(plant, Inputs(delta_s, delta_r, rate_s, rate_r), boat, environment, wind(t), current(t),
                              exact)
        parts = [plant_dot]
        if servo:
            parts.append(np.array([rate_s, rate_r]))
        parts.append(np.asarray(controller.derivative(t, plant, ctrl, cell["memory"]), dtype=float))
        return np.concatenate(parts)

    act0 = []
    if servo:
        act0 = [scenario.initial.get("delta_s", 0.0), scenario.initial.get("delta_r", 0.0)]  # centred unless given
    y0 = np.concatenate([plant0, np.asarray(act0, dtype=float), np.asarray(ctrl0, dtype=float)])

    times = output_times(scenario.t_final, scenario.output_dt)
    samples = np.asarray(controller.sample_times(scenario.t_final), dtype=float)
    cuts = np.concatenate([samples, np.asarray(controller.breakpoints(scenario.t_final), dtype=float)])
    edges = np.unique(np.concatenate([[0.0, scenario.t_final], cuts[(cuts > 0) & (cuts < scenario.t_final)]]))

    rows: list[np.ndarray] = []
    extras: list[dict] = []

    def record(t, y):
        delta_s, delta_r, _, _ = angles(t, y)
        rows.append(np.concatenate([[t], y[:n_plant], [float(delta_s), float(delta_r)]]))
        extras.append(controller.outputs(t, y[:n_plant], y[n_plant + n_act:], cell["memory"]))

    solver_class = _SOLVERS[scenario.solver.method]
    success, message = True, "ok"
    y = y0
    next_out = 0
    sample_set = set(np.round(samples, 12))
    for t_start, t_end in zip(edges[:-1], edges[1:]):
        if round(t_start, 12) in sample_set:
            ctrl, cell["memory"] = controller.update(t_start, y[:n_plant], y[n_plant + n_act:], cell["memory"])
            y = np.concatenate([y[:n_plant + n_act], np.asarray(ctrl, dtype=float)])
        while next_out < len(times) and times[next_out] <= t_start + 1e-12:
            record(times[next_out], y)
            next_out += 1
        # a row at t_end (but the last) is left to the next segment: after a sample's update, as the hold
        # is right-continuous (row 0 too)
        horizon = t_end + 1e-12 if t_end == edges[-1] else t_end - 1e-12
        # first try the whole segment (at most max_step): short segments between samples then cost one
        # step, not scipy's initial step selection and its small first step; a step too long is rejected
        solver = solver_class(fun, t_start, y, t_end, max_step=scenario.solver.max_step,
                              rtol=scenario.solver.rtol, atol=scenario.solver.atol,
                              first_step=min(scenario.solver.max_step, t_end - t_start))
        while solver.status == "running":
            step_message = solver.step()
            if solver.status == "failed":
                success, message = False, f"solver failed at t = {solver.t:.6g} s: {step_message}"
                break
            if not np.all(np.isfinite(solver.y)):
                success, message = False, f"the state became non-finite at t = {solver.t:.6g} s"
                break
            if next_out < len(times) and times[next_out] <= min(solver.t + 1e-12, horizon):
                dense = solver.dense_output()
                while next_out < len(times) and times[next_out] <= min(solver.t + 1e-12, horizon):
                    record(times[next_out], dense(times[next_out]))
                    next_out += 1
        if not success:
            break
        y = solver.y

    return _result(scenario, model, rows, extras, wind, current, success, message)


def _result(scenario, model, rows, extras, wind, current, success, message) -> Result:
    names = ["t", *model.state_names, "delta_s", "delta_r"]
    table = np.array(rows).reshape(len(rows), len(names))
    columns = {name: table[:, k] for k, name in enumerate(names)}
    states = table[:, 1:1 + len(model.state_names)]
    columns.update(diagnostics(model, states, wind(columns["t"]), current(columns["t"])))
    for key in (extras[0] if extras else {}):
        columns[key] = np.array([float(e[key]) for e in extras])
    return Result(columns=columns, success=success, message=message, scenario=scenario)

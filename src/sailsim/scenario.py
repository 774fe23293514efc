"""The scenario: everything one simulation needs, as frozen data.

A scenario file (TOML) maps one to one onto :class:`Scenario`; :mod:`sailsim.io` reads and writes
it.  Every default documented here is the one a file gets when it leaves the key out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .params import Boat, Current, Environment, GustyWind, ScheduledWind, TidalCurrent, Wind, param

__all__ = ["OpenLoop", "HeadingReference", "HeadingControl", "Replay", "Mission", "Solver", "Actuators",
           "Sensors", "Scenario",
           "MODELS", "FORCE_MODES", "SOLVER_METHODS", "WIND_MODELS", "CURRENT_MODELS", "CONTROL_MODES"]

MODELS = ("3dof", "4dof", "6dof")
FORCE_MODES = ("exact", "simplified")
SOLVER_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
SOLVER_ENGINES = ("auto", "numpy", "jax")
ACTUATOR_KINDS = ("ideal", "servo")
SAIL_RULES = ("optimal",)
SAMPLING_MODES = ("continuous",)
REPLAY_KINDS = ("heading", "angles")
#: ``[wind] model`` and ``[current] model`` -> the dataclass their table is read into.
WIND_MODELS = {"constant": Wind, "gusty": GustyWind, "schedule": ScheduledWind}
CURRENT_MODELS = {"constant": Current, "tidal": TidalCurrent}


@dataclass(frozen=True)
class OpenLoop:
    """``[control] mode = "open_loop"``: sail and rudder angles held constant."""

    mode: str = param("open_loop", unit="-", check="any", doc='"open_loop"')
    delta_s: float = param(0.0, unit="rad", check="any", doc="sail angle delta_s, held")
    delta_r: float = param(0.0, unit="rad", check="any", doc="rudder angle delta_r, held")


@dataclass(frozen=True)
class HeadingReference:
    """``[control.reference]``: ``psi_r(t) = headings[i] + rate * max(t - ramp_start, 0)``.

    ``i`` is the last index with ``times[i] <= t`` (``headings[0]`` also before ``times[0]``): steps held
    from each time on, plus an optional ramp of ``rate`` from ``ramp_start`` on (a pure ramp: one heading
    and a rate).  ``times`` strictly increasing, as many as ``headings`` (checked by :mod:`sailsim.io`).
    """

    times: tuple[float, ...] = param(unit="s", check="nonnegative",
                                     doc="times the headings start", required=True)
    headings: tuple[float, ...] = param(unit="rad", check="any",
                                        doc="reference headings psi_r, held from each time on", required=True)
    rate: float = param(0.0, unit="rad/s", check="any", doc="ramp rate added to the steps from ramp_start on")
    ramp_start: float = param(0.0, unit="s", check="nonnegative", doc="time the ramp starts")


@dataclass(frozen=True, kw_only=True)
class HeadingControl:
    """``[control] mode = "heading"``: the backstepping heading controller (19)-(22) of section 4.1,
    the rudder allocation through ``asin(sat_1(.))`` and a sail rule.  Defaults: the paper's gains.

    The reference is ``[control.reference]``, or, with a ``[mission]``, the guidance's (then the
    reference table must be absent)."""

    mode: str = param("heading", unit="-", check="any", doc='"heading"')
    k1: float = param(4.0, unit="1/s", check="positive",
                      doc="k1: omega_3d = -k1 sin(psi - psi_r) + psi_r_dot")
    k2: float = param(1.4, unit="1/s^2", check="positive", doc="k2: heading error gain of (22)")
    k3: float = param(2.5, unit="1/s", check="positive", doc="k3: yaw-rate error gain of (22)")
    k4: float = param(0.2, unit="1/s", check="nonnegative",
                      doc="k4: gain of the disturbance estimate (21); 0 turns it off")
    sail: str | float = param("optimal", unit="rad", check="any",
                              doc='"optimal" (section 4.2) or a fixed sail angle delta_s')
    sampling: str | float = param("continuous", unit="Hz", check="positive",
                                  doc='"continuous" or a sample rate (zero-order hold)')
    reference: HeadingReference | None = param(None, unit="-",
                                               doc="[control.reference] table (absent with a [mission])")


@dataclass(frozen=True, kw_only=True)
class Replay:
    """``[control] mode = "replay"``: the commands a program sent over the wire (``sailsim serve`` writes
    it), over the scenario's own controller ``[control.fallback]`` (:mod:`sailsim.control.remote`).

    Command ``i`` arrived at ``arrivals[i]`` and took effect at the sample instant ``times[i]``;
    ``kinds[i]`` is ``"heading"`` (``values[i] = [psi_ref, 0]``: a heading target, tracked by the heading
    controller) or ``"angles"`` (``values[i] = [delta_s, delta_r]``, held).  After ``stale_after`` without a
    command the fallback is in charge again, as it is before the first one."""

    mode: str = param("replay", unit="-", check="any", doc='"replay"')
    period: float = param(0.1, unit="s", check="positive", doc="sample period of the received commands")
    stale_after: float = param(5.0, unit="s", check="positive",
                               doc="the fallback takes over after this long without a command")
    times: tuple[float, ...] = param((), unit="s", check="nonnegative",
                                     doc="sample instant each command took effect")
    arrivals: tuple[float, ...] = param((), unit="s", check="nonnegative", doc="time each command arrived")
    kinds: tuple[str, ...] = param((), unit="-", check="any", doc='"heading" or "angles", per command')
    values: tuple[tuple[float, float], ...] = param((), unit="rad", check="any",
                                                    doc="[psi_ref, 0] or [delta_s, delta_r], per command")
    fallback: OpenLoop | HeadingControl = param(OpenLoop(), unit="-",
                                                doc="[control.fallback]: the scenario's own controller")


@dataclass(frozen=True, kw_only=True)
class Mission:
    """``[mission]``: waypoints sailed in order by the guidance of :mod:`sailsim.control.guidance`,
    which sets the reference of the heading controller of ``[control]``.

    Positions are inertial ``[north, west]`` (m); angles are measured from the true wind's direction.
    The no-go zone is ``|heading - wind direction| < no_go``: a mark inside it is reached by beating
    (close-hauled at ``no_go``) and tacking when the boat leaves a corridor of half-width ``corridor``
    about the wind's axis through the mark, or when the mark comes outside the zone (the layline).
    ``run_no_go > 0`` does the same downwind (broad reaches at ``pi - run_no_go``, gybes); 0: the boat
    runs dead downwind, the default boat's best downwind VMG.  The default ``no_go`` is the default
    boat's best upwind VMG angle in its steady polar (50 deg, for 3 to 8 m/s of wind).
    """

    waypoints: tuple[tuple[float, float], ...] = param(unit="m", check="any",
                                                       doc="marks [north, west], sailed in order",
                                                       required=True)
    radius: float = param(5.0, unit="m", check="positive", doc="a mark is reached within this distance of G")
    no_go: float = param(0.8726646259971648, unit="rad", check="acute",
                         doc="half-angle of the no-go zone about the wind, the close-hauled angle")
    run_no_go: float = param(0.0, unit="rad", check="acute_or_zero",
                             doc="half-angle of the downwind no-go zone (0: none)")
    corridor: float = param(25.0, unit="m", check="positive",
                            doc="half-width of the tacking corridor about the wind's axis through the mark")
    lookahead: float = param(0.0, unit="m", check="nonnegative",
                             doc="line following: line-of-sight lookahead along the leg "
                                 "(0: head for the mark)")
    station_keeping: bool = param(False, unit="-", check="any",
                                  doc="after the last mark, stay within radius of it "
                                      "(else hold the last heading)")
    stall_speed: float = param(0.25, unit="m/s", check="positive",
                               doc="in irons: speed through the water below this, "
                                   "heading in the no-go zone ...")
    stall_time: float = param(5.0, unit="s", check="positive",
                              doc="... for this long: bear away to a beam reach")
    recover_speed: float = param(0.6, unit="m/s", check="positive",
                                 doc="the recovery ends at this speed, heading out of the no-go zone")
    rate: float = param(2.0, unit="Hz", check="positive", doc="guidance sample rate")


@dataclass(frozen=True)
class Solver:
    """``[solver]``: the scipy integrator.

    Defaults are the paper's setting (section 5): a variable-step Runge-Kutta (RK45, Matlab's ode45
    with its default tolerances, rtol 1e-3 and atol 1e-6) with a maximum step of 0.5 s.
    """

    method: str = param("RK45", unit="-", check="any", doc="one of " + ", ".join(SOLVER_METHODS))
    max_step: float = param(0.5, unit="s", check="positive", doc="largest integration step")
    rtol: float = param(1e-3, unit="1", check="relative_tolerance",
                        doc="relative tolerance (at least 100 float epsilons, as scipy takes it; below 1)")
    atol: float = param(1e-6, unit="SI", check="tolerance",
                        doc="absolute tolerance, in each state's unit "
                            "(below 1: an error of 1 rad is no answer)")
    engine: str = param("auto", unit="-", check="any",
                        doc='"numpy", "jax" (RK45 compiled, the same steps) or "auto" (jax where installed)')
    max_steps: int = param(1_000_000, unit="1", check="positive",
                           doc="step budget of a run: past it the run stops (exit 1) with its rows so far")
    max_wall_time: float = param(math.inf, unit="s", check="positive_or_inf",
                                 doc="wall-clock budget of a run (inf: none)")


@dataclass(frozen=True)
class Actuators:
    """``[actuators]``: ``kind = "ideal"`` (angles follow commands at once, delta_dot = 0) or ``"servo"``.

    A servo makes each angle a state: ``delta_dot = clip((command - delta) / time_constant, -rate_max,
    rate_max)``, a first-order lag that is also rate-limited (``rate_max = inf`` for a pure lag).
    Its ``delta_dot`` enters the apparent velocities of the sail and rudder (eqs. 1, 3).  The servo
    angles start from ``[initial] delta_s, delta_r``, 0 (centred) where not given.
    """

    kind: str = param("ideal", unit="-", check="any", doc='"ideal" or "servo"')
    sail_time_constant: float = param(0.5, unit="s", check="positive", doc="sail servo time constant")
    sail_rate_max: float = param(math.radians(30.0), unit="rad/s", check="positive_or_inf",
                                 doc="sail servo rate limit")
    rudder_time_constant: float = param(0.1, unit="s", check="positive", doc="rudder servo time constant")
    rudder_rate_max: float = param(math.radians(60.0), unit="rad/s", check="positive_or_inf",
                                   doc="rudder servo rate limit")


@dataclass(frozen=True)
class Sensors:
    """``[sensors]``: seeded measurement noise and bias on what the controller observes, never on the
    physics (:func:`sailsim.sim.sensors.measure`).  The measurements are taken at ``rate`` and held between
    updates; each channel reads ``true + bias + std * n`` with ``n`` a standard normal draw that depends
    only on ``seed``, the update's number and the channel, so a seed gives the same run on every engine.
    The wind instrument's errors shift both the apparent and the true wind; all defaults are 0 (exact)."""

    rate: float = param(10.0, unit="Hz", check="positive", doc="update rate of the measurements")
    seed: int = param(0, unit="-", check="seed", doc="seed of the noise")
    heading_std: float = param(0.0, unit="rad", check="nonnegative", doc="heading noise, standard deviation")
    heading_bias: float = param(0.0, unit="rad", check="any", doc="heading bias")
    yaw_rate_std: float = param(0.0, unit="rad/s", check="nonnegative",
                                doc="yaw rate noise, standard deviation")
    yaw_rate_bias: float = param(0.0, unit="rad/s", check="any", doc="yaw rate bias")
    position_std: float = param(0.0, unit="m", check="nonnegative",
                                doc="position noise per axis, standard deviation")
    speed_std: float = param(0.0, unit="m/s", check="nonnegative", doc="speed through the water, noise std")
    speed_bias: float = param(0.0, unit="m/s", check="any", doc="speed through the water, bias")
    wind_angle_std: float = param(0.0, unit="rad", check="nonnegative",
                                  doc="wind angle noise, standard deviation")
    wind_angle_bias: float = param(0.0, unit="rad", check="any", doc="wind angle bias")
    wind_speed_std: float = param(0.0, unit="m/s", check="nonnegative",
                                  doc="wind speed noise, standard deviation")
    wind_speed_bias: float = param(0.0, unit="m/s", check="any", doc="wind speed bias")


def _table(factory, doc: str):
    """A field holding an optional table of the scenario, ``factory()`` (its defaults) where absent."""
    return field(default_factory=factory,
                 metadata={"unit": "-", "check": "any", "doc": doc, "required": False})


@dataclass(frozen=True)
class Scenario:
    """One simulation: model, boat, environment, disturbances, initial state, control, solver."""

    boat: Boat = param(unit="-", doc="[boat] table: preset, file or inline tables", required=True)
    model: str = param("3dof", unit="-", check="any", doc='"3dof", "4dof" or "6dof"')
    t_final: float = param(100.0, unit="s", check="positive", doc="simulated time")
    output_dt: float = param(0.5, unit="s", check="positive", doc="time between output rows")
    forces: str = param("exact", unit="-", check="any",
                        doc='"exact" foil force of (1) with (11), or "simplified" (12)-(13)')
    environment: Environment = _table(Environment, "[environment]")
    wind: Wind = _table(Wind, "[wind]")
    current: Current = _table(Current, "[current]")
    initial: dict[str, float] = field(default_factory=dict,
                                      metadata={"unit": "SI", "check": "any",
                                                "doc": "[initial] state by column name; "
                                                       "missing ones are zero",
                                                "required": False})
    control: OpenLoop | HeadingControl | Replay = _table(OpenLoop, "[control]")
    mission: Mission | None = param(None, unit="-",
                                    doc="[mission]: waypoints for the guidance (absent: none)")
    actuators: Actuators = _table(Actuators, "[actuators]")
    solver: Solver = _table(Solver, "[solver]")
    sensors: Sensors | None = param(None, unit="-",
                                    doc="[sensors]: measurement noise (absent: exact measurements)")
    origin: tuple[float, float] | None = param(None, unit="deg", check="any",
                                               doc="[latitude, longitude] of the frame's origin, "
                                                   "WGS 84 (sailsim serve)")


#: ``[control] mode`` -> the dataclass its table is read into (its controller: ``sailsim.control.BUILDERS``).
CONTROL_MODES = {"open_loop": OpenLoop, "heading": HeadingControl, "replay": Replay}

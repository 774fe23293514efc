"""Frozen parameter dataclasses: the boat, the environment, wind and current.

Every field carries its unit, its admissible range and a one-line description in
``dataclasses.field(metadata=...)``; :mod:`sailsim.io` validates files against that metadata,
so the checks and the documentation of a field live in one place.

Values are floats for one boat; batched code may put broadcastable arrays in the same fields
(validation happens once, at the file boundary, not here).  Frames and symbols follow the paper
(Saoud et al.), as ``docs/conventions.md`` says: body frame at G, x forward, y to port, z up.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field
from typing import Any

__all__ = [
    "FoilModel",
    "Sail",
    "Rudder",
    "Keel",
    "Hull",
    "Limits",
    "SixDof",
    "Boat",
    "Environment",
    "Wind",
    "GustyWind",
    "ScheduledWind",
    "Current",
    "TidalCurrent",
    "param",
]

#: Checks understood by the validator: name -> (predicate, words for the error message).
CHECKS: dict[str, tuple[Any, str]] = {
    "any": (lambda x: math.isfinite(x), "a finite number"),
    "positive": (lambda x: math.isfinite(x) and x > 0, "a finite number > 0"),
    "nonnegative": (lambda x: math.isfinite(x) and x >= 0, "a finite number >= 0"),
    "angle_limit": (lambda x: math.isfinite(x) and 0 < x <= math.pi, "an angle in (0, pi]"),
    "angle_spread": (lambda x: math.isfinite(x) and 0 <= x <= math.pi, "an angle in [0, pi]"),
    "positive_or_inf": (lambda x: not math.isnan(x) and x > 0, "a number > 0 (inf allowed)"),
    "acute": (lambda x: math.isfinite(x) and 0 < x < math.pi / 2, "an angle in (0, pi/2)"),
    "acute_or_zero": (lambda x: math.isfinite(x) and 0 <= x < math.pi / 2, "an angle in [0, pi/2)"),
    "seed": (lambda x: 0 <= x < 2**64, "from 0 to 2^64 - 1"),  # the engines hash seeds as 64-bit integers
    # scipy raises a relative tolerance below 100 epsilons to that; 1 or more: errors as large as the state
    "relative_tolerance": (lambda x: 100 * 2.0**-52 <= x < 1, "a number in [2.22e-14, 1)"),
    "tolerance": (lambda x: 0 < x < 1, "a number in (0, 1)"),
    # no body of the solar system pulls harder at its surface or cloud tops than Jupiter, 24.8 m/s^2
    "gravity": (lambda x: math.isfinite(x) and 0 < x <= 100, "a number in (0, 100]"),
}


def param(default: Any = None, *, unit: str, check: str = "any", doc: str, required: bool = False,
          kw_only: Any = MISSING):
    """A dataclass field with its unit, admissible range (a key of ``CHECKS``) and description
    (``kw_only=True``: keyword-only in the constructor, as a model selector ahead of positional fields)."""
    metadata = {"unit": unit, "check": check, "doc": doc, "required": required}
    if isinstance(default, (list, tuple)):
        return field(default=tuple(default), metadata=metadata, kw_only=kw_only)
    if required:
        return field(metadata=metadata, kw_only=kw_only)
    return field(default=default, metadata=metadata, kw_only=kw_only)


@dataclass(frozen=True, kw_only=True)
class FoilModel:
    """The lift and drag coefficient model of a foil (:mod:`sailsim.physics.coefficients`), keyword-only.

    ``model`` names the model; the other fields are its parameters, None where the model does not use
    them (the file boundary, :mod:`sailsim.io_foils`, checks that each model gets its own and no other).
    ``"paper"``: (11) with ``c0, c1``; ``"stall"``: attached flow below stall, the flat plate beyond it,
    with ``c0, aspect_ratio, cl_max`` (``oswald``, ``cd_max`` default 0.9, 2.0); ``"table"``: the
    coefficients of ``table_alpha`` (rad, -pi to pi), ``table_cl``, ``table_cd`` (in files:
    ``table = "file.csv"``, columns ``alpha_deg, cl, cd``).
    """

    model: str = param(
        "paper", unit="-", check="any", doc='coefficient model: "paper" (11), "stall" or "table"'
    )
    c0: float | None = param(
        None, unit="1", check="nonnegative", doc="drag coefficient at zero lift (paper, stall)"
    )
    c1: float | None = param(
        None, unit="1", check="positive", doc="lift coefficient amplitude of (11) (paper)"
    )
    aspect_ratio: float | None = param(
        None, unit="1", check="positive", doc="aspect ratio AR, lift slope 2 pi AR / (AR + 2) (stall)"
    )
    cl_max: float | None = param(
        None, unit="1", check="positive", doc="maximum lift coefficient, at stall (stall)"
    )
    oswald: float | None = param(
        None, unit="1", check="positive", doc="span efficiency e of C_L^2 / (pi e AR), default 0.9 (stall)"
    )
    cd_max: float | None = param(None, unit="1", check="positive", doc="drag at 90 deg, default 2.0 (stall)")
    table_alpha: tuple[float, ...] | None = param(
        None, unit="rad", check="any", doc="angles of attack of the table, increasing, -pi to pi (table)"
    )
    table_cl: tuple[float, ...] | None = param(
        None, unit="1", check="any", doc="lift coefficient at each angle (table)"
    )
    table_cd: tuple[float, ...] | None = param(
        None, unit="1", check="nonnegative", doc="drag coefficient at each angle (table)"
    )


@dataclass(frozen=True)
class Sail(FoilModel):
    """Sail, eqs. (1)-(2), a coefficient model (:class:`FoilModel`); lever ``GG_s = r i - l i_s + h k``."""

    area: float = param(unit="m^2", check="positive", doc="sail area S_s", required=True)
    r: float = param(unit="m", check="any", doc="r_s: G to the mast, forward along i", required=True)
    l: float = param(
        unit="m", check="nonnegative", doc="l_s: mast to the centre of effort along -i_s", required=True
    )
    h: float = param(unit="m", check="any", doc="h_s: centre of effort above G", required=True)


@dataclass(frozen=True)
class Rudder(FoilModel):
    """Rudder, eqs. (3)-(5), a coefficient model (:class:`FoilModel`); lever ``GG_r = -r i - l i_r - h k``."""

    area: float = param(unit="m^2", check="positive", doc="rudder area S_r", required=True)
    r: float = param(unit="m", check="positive", doc="r_r: G to the rudder stock, aft", required=True)
    l: float = param(
        unit="m", check="nonnegative", doc="l_r: stock to the centre of effort along -i_r", required=True
    )
    h: float = param(unit="m", check="any", doc="h_r: centre of effort below G", required=True)


@dataclass(frozen=True)
class Keel(FoilModel):
    """Keel, eqs. (6)-(7), a coefficient model (:class:`FoilModel`); lever ``GG_k = -h k``."""

    area: float = param(unit="m^2", check="positive", doc="keel area S_k", required=True)
    h: float = param(unit="m", check="any", doc="h_k: centre of effort below G", required=True)


@dataclass(frozen=True)
class Hull:
    """Mass, inertia, restoring arm and resistance coefficients (sections 3.1.4, 3.1.5, 3.2)."""

    m: float = param(unit="kg", check="positive", doc="mass m_0", required=True)
    m11: float = param(unit="kg", check="positive", doc="surge mass m + a11", required=True)
    m22: float = param(unit="kg", check="positive", doc="sway mass m + a22", required=True)
    J33: float = param(unit="kg m^2", check="positive", doc="yaw inertia I_z + a66", required=True)
    J11: float = param(
        unit="kg m^2", check="positive", doc="roll inertia I_x + a44 (4-DOF, 6-DOF)", required=True
    )
    l_phi: float = param(
        unit="m", check="positive", doc="transverse metacentric height (roll restoring arm)", required=True
    )
    resistance_quadratic: tuple[float, float, float] = param(
        unit="N s^2/m^2", check="nonnegative", doc="c_1^i, c_1^j, c_1^k of 3.1.4 (x, y, z)", required=True)
    resistance_linear: tuple[float, float, float] = param(
        unit="N s/m", check="nonnegative", doc="c_2^i, c_2^j, c_2^k of 3.1.4 (x, y, z)", required=True)
    rotational_quadratic: tuple[float, float, float] = param(
        unit="N m s^2", check="nonnegative", doc="c_3 of 3.1.4 (roll, pitch, yaw)", required=True)
    rotational_linear: tuple[float, float, float] = param(
        unit="N m s", check="nonnegative", doc="c_4 of 3.1.4 (roll, pitch, yaw)", required=True)


@dataclass(frozen=True)
class Limits:
    """Actuator travel, and where a run ends as a physical event (:meth:`sailsim.sim.core.Loop.event`).

    ``capsize_heel``: the restoring moment of 3.1.5, ``-m g l_phi sin(phi)``, is largest at 90 degrees of heel
    and reverses beyond it, so past ``pi/2`` (the default) the model's boat does not come back up: it has
    capsized (and its sail is in the water, where no term of the model follows it).  ``sternway_max``: the
    hull's resistance and the keel were fitted for headway; sternway faster than this (1 m/s by default,
    half the default boat's top speed ahead) is outside what the model describes.
    """

    delta_r_max: float = param(
        math.radians(35.0), unit="rad", check="angle_limit", doc="rudder limit |delta_r|"
    )
    delta_s_max: float = param(
        math.radians(90.0), unit="rad", check="angle_limit", doc="sail limit |delta_s|"
    )
    capsize_heel: float = param(math.pi / 2, unit="rad", check="angle_limit",
                                doc="heel |phi| past which the boat has capsized (4-DOF, 6-DOF)")
    sternway_max: float = param(1.0, unit="m/s", check="positive", doc="largest sternway the model covers")


@dataclass(frozen=True)
class SixDof:
    """What the 6-DOF model needs beyond the 4-DOF one (heave and pitch), section 3.1.5 and (9).

    ``None`` means "derive from the rest of the boat" (see :func:`sailsim.presets.complete_six_dof`).
    """

    m33: float | None = param(
        unit="kg", check="positive", doc="heave mass m + a33 (default: m22, the paper's m22 ~ m33)"
    )
    J22: float | None = param(
        unit="kg m^2", check="positive", doc="pitch inertia I_y + a55 (default: J33, slender hull)"
    )
    displaced_volume: float | None = param(
        unit="m^3", check="positive", doc="displaced volume at rest (default: m / rho_water, floating level)")
    waterplane_area: float | None = param(
        unit="m^2",
        check="positive",
        doc="waterplane area (default: 5.3 * volume^(2/3), the default hull's ratio)",
    )
    gm_longitudinal: float | None = param(
        unit="m",
        check="positive",
        doc="longitudinal metacentric height (default: 11 * l_phi, the default hull's ratio)",
    )
    heave_damping: float | None = param(
        unit="N s/m",
        check="nonnegative",
        doc="linear heave damping added to the hull's (default: 20 % of critical)",
    )
    pitch_damping: float | None = param(
        unit="N m s",
        check="nonnegative",
        doc="linear pitch damping added to the hull's (default: 20 % of critical)",
    )


@dataclass(frozen=True)
class Boat:
    """A whole boat: what a boat file holds."""

    name: str = param(unit="-", check="any", doc="a name for the boat", required=True)
    sail: Sail = param(unit="-", doc="[sail] table", required=True)
    rudder: Rudder = param(unit="-", doc="[rudder] table", required=True)
    keel: Keel = param(unit="-", doc="[keel] table", required=True)
    hull: Hull = param(unit="-", doc="[hull] table", required=True)
    limits: Limits = field(
        default_factory=Limits,
        metadata={"unit": "-", "check": "any", "doc": "[limits] table", "required": False},
    )
    six_dof: SixDof = field(
        default_factory=SixDof,
        metadata={"unit": "-", "check": "any", "doc": "[six_dof] table", "required": False},
    )


@dataclass(frozen=True)
class Environment:
    """Physical constants: the only place densities and gravity live."""

    rho_air: float = param(1.225, unit="kg/m^3", check="positive", doc="air density")
    rho_water: float = param(1025.0, unit="kg/m^3", check="positive", doc="water density")
    g: float = param(9.81, unit="m/s^2", check="gravity", doc="gravity")


@dataclass(frozen=True)
class Wind:
    """``[wind] model = "constant"``: a steady, uniform true wind.

    ``direction`` is where the wind comes FROM, measured like psi (0: North, pi/2: West); the other
    models keep ``speed`` and ``direction`` as their mean (gusty) or initial (schedule) wind.
    :mod:`sailsim.environment` turns every model into a function of time.
    """

    model: str = param(
        "constant", unit="-", check="any", doc='"constant", "gusty" or "schedule"', kw_only=True
    )
    speed: float = param(0.0, unit="m/s", check="nonnegative", doc="true wind speed")
    direction: float = param(
        0.0, unit="rad", check="any", doc="where the wind comes from, counter-clockwise from North"
    )


@dataclass(frozen=True)
class GustyWind(Wind):
    """``[wind] model = "gusty"``: gusts and shifts, two independent Ornstein-Uhlenbeck processes.

    ``speed(t) = max(speed + g(t), 0)``, ``direction(t) = direction + s(t)``, with ``g`` and ``s``
    stationary OU processes of standard deviations ``gust_std``, ``shift_std`` and correlation times
    ``gust_time_constant``, ``shift_time_constant``, drawn from ``seed`` on the grid ``k * grid_dt``
    (exact discretisation) and interpolated linearly in between.
    """

    model: str = param("gusty", unit="-", check="any", doc='"gusty"', kw_only=True)
    gust_std: float = param(
        1.0, unit="m/s", check="nonnegative", doc="standard deviation of the speed about its mean"
    )
    gust_time_constant: float = param(10.0, unit="s", check="positive", doc="correlation time of the gusts")
    shift_std: float = param(
        math.radians(10.0), unit="rad", check="angle_spread",
        doc="standard deviation of the direction (at most pi: beyond, the wind comes from anywhere)"
    )
    shift_time_constant: float = param(60.0, unit="s", check="positive", doc="correlation time of the shifts")
    seed: int = param(0, unit="-", check="seed", doc="seed of the random gusts and shifts")
    grid_dt: float = param(1.0, unit="s", check="positive", doc="time step of the sampled processes")


@dataclass(frozen=True, kw_only=True)
class ScheduledWind(Wind):
    """``[wind] model = "schedule"``: the wind is ``(speed, direction)`` at ``t = 0`` and
    ``(speeds[i], directions[i])`` at ``times[i]``, linear in between, held after the last time.

    ``times`` strictly increasing and > 0, one speed and one direction per time (checked by
    :mod:`sailsim.io`); a direction change of more than pi is taken as given (no wrapping), so the
    wind veers or backs the way the numbers say.  Two close times make a sudden change.
    """

    model: str = param("schedule", unit="-", check="any", doc='"schedule"', kw_only=True)
    times: tuple[float, ...] = param(
        unit="s", check="positive", doc="times of the scheduled winds", required=True
    )
    speeds: tuple[float, ...] = param(
        unit="m/s", check="nonnegative", doc="true wind speed at each time", required=True
    )
    directions: tuple[float, ...] = param(
        unit="rad", check="any", doc="wind direction (from) at each time", required=True
    )


@dataclass(frozen=True)
class Current:
    """``[current] model = "constant"``: a steady, uniform water current, inertial frame."""

    model: str = param("constant", unit="-", check="any", doc='"constant" or "tidal"', kw_only=True)
    velocity: tuple[float, float] = param(
        (0.0, 0.0), unit="m/s", check="any", doc="current velocity [north, west]"
    )


@dataclass(frozen=True)
class TidalCurrent(Current):
    """``[current] model = "tidal"``: ``v_c(t) = velocity + amplitude sin(2 pi t / period + phase)``
    (inertial frame, [north, west]); the default period is the M2 tide's, 12.42 h."""

    model: str = param("tidal", unit="-", check="any", doc='"tidal"', kw_only=True)
    amplitude: tuple[float, float] = param(
        (0.0, 0.0), unit="m/s", check="any", doc="tidal amplitude [north, west]"
    )
    period: float = param(44712.0, unit="s", check="positive", doc="tidal period")
    phase: float = param(0.0, unit="rad", check="any", doc="phase at t = 0")

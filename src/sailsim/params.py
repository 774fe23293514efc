"""Frozen parameter dataclasses: the boat, the environment, wind and current.

Every field carries its unit, its admissible range and a one-line description in
``dataclasses.field(metadata=...)``; :mod:`sailsim.io` validates files against that metadata,
so the checks and the documentation of a field live in one place.

Values are floats for one boat; batched code may put broadcastable arrays in the same fields
(validation happens once, at the file boundary, not here).  Frames and symbols follow the paper
(Saoud et al.) and ``shared/design.md``: body frame at G, x forward, y to port, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Sail",
    "Rudder",
    "Keel",
    "Hull",
    "Limits",
    "SixDof",
    "Boat",
    "Environment",
    "Wind",
    "Current",
    "param",
]

#: Checks understood by the validator: name -> (predicate, words for the error message).
CHECKS: dict[str, tuple[Any, str]] = {
    "any": (lambda x: math.isfinite(x), "a finite number"),
    "positive": (lambda x: math.isfinite(x) and x > 0, "a finite number > 0"),
    "nonnegative": (lambda x: math.isfinite(x) and x >= 0, "a finite number >= 0"),
    "angle_limit": (lambda x: math.isfinite(x) and 0 < x <= math.pi, "an angle in (0, pi]"),
    "positive_or_inf": (lambda x: not math.isnan(x) and x > 0, "a number > 0 (inf allowed)"),
}


def param(default: Any = None, *, unit: str, check: str = "any", doc: str, required: bool = False):
    """A dataclass field with its unit, admissible range (a key of ``CHECKS``) and description."""
    metadata = {"unit": unit, "check": check, "doc": doc, "required": required}
    if isinstance(default, (list, tuple)):
        return field(default=tuple(default), metadata=metadata)
    if required:
        return field(metadata=metadata)
    return field(default=default, metadata=metadata)


@dataclass(frozen=True)
class Sail:
    """Sail, eqs. (1)-(2) with the coefficient model (11); lever ``GG_s = r i - l i_s + h k``."""

    area: float = param(unit="m^2", check="positive", doc="sail area S_s", required=True)
    c0: float = param(unit="1", check="nonnegative", doc="drag coefficient at zero incidence, model (11)", required=True)
    c1: float = param(unit="1", check="positive", doc="lift coefficient amplitude, model (11)", required=True)
    r: float = param(unit="m", check="any", doc="r_s: G to the mast, forward along i", required=True)
    l: float = param(unit="m", check="nonnegative", doc="l_s: mast to the centre of effort along -i_s", required=True)
    h: float = param(unit="m", check="any", doc="h_s: centre of effort above G", required=True)


@dataclass(frozen=True)
class Rudder:
    """Rudder, eqs. (3)-(5); lever ``GG_r = -r i - l i_r - h k``."""

    area: float = param(unit="m^2", check="positive", doc="rudder area S_r", required=True)
    c0: float = param(unit="1", check="nonnegative", doc="drag coefficient at zero incidence, model (11)", required=True)
    c1: float = param(unit="1", check="positive", doc="lift coefficient amplitude, model (11)", required=True)
    r: float = param(unit="m", check="positive", doc="r_r: G to the rudder stock, aft", required=True)
    l: float = param(unit="m", check="nonnegative", doc="l_r: stock to the centre of effort along -i_r", required=True)
    h: float = param(unit="m", check="any", doc="h_r: centre of effort below G", required=True)


@dataclass(frozen=True)
class Keel:
    """Keel, eqs. (6)-(7); lever ``GG_k = -h k``."""

    area: float = param(unit="m^2", check="positive", doc="keel area S_k", required=True)
    c0: float = param(unit="1", check="nonnegative", doc="drag coefficient at zero incidence, model (11)", required=True)
    c1: float = param(unit="1", check="positive", doc="lift coefficient amplitude, model (11)", required=True)
    h: float = param(unit="m", check="any", doc="h_k: centre of effort below G", required=True)


@dataclass(frozen=True)
class Hull:
    """Mass, inertia, restoring arm and resistance coefficients (sections 3.1.4, 3.1.5, 3.2)."""

    m: float = param(unit="kg", check="positive", doc="mass m_0", required=True)
    m11: float = param(unit="kg", check="positive", doc="surge mass m + a11", required=True)
    m22: float = param(unit="kg", check="positive", doc="sway mass m + a22", required=True)
    J33: float = param(unit="kg m^2", check="positive", doc="yaw inertia I_z + a66", required=True)
    J11: float = param(unit="kg m^2", check="positive", doc="roll inertia I_x + a44 (4-DOF, 6-DOF)", required=True)
    l_phi: float = param(unit="m", check="positive", doc="transverse metacentric height (roll restoring arm)", required=True)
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
    """Actuator travel."""

    delta_r_max: float = param(math.radians(35.0), unit="rad", check="angle_limit", doc="rudder limit |delta_r|")
    delta_s_max: float = param(math.radians(90.0), unit="rad", check="angle_limit", doc="sail limit |delta_s|")


@dataclass(frozen=True)
class SixDof:
    """What the 6-DOF model needs beyond the 4-DOF one (heave and pitch), section 3.1.5 and (9).

    ``None`` means "derive from the rest of the boat" (see :func:`sailsim.presets.complete_six_dof`).
    """

    m33: float | None = param(unit="kg", check="positive", doc="heave mass m + a33 (default: m22, the paper's m22 ~ m33)")
    J22: float | None = param(unit="kg m^2", check="positive", doc="pitch inertia I_y + a55 (default: J33, slender hull)")
    displaced_volume: float | None = param(
        unit="m^3", check="positive", doc="displaced volume at rest (default: m / rho_water, floating level)")
    waterplane_area: float | None = param(
        unit="m^2", check="positive", doc="waterplane area (default: 5.3 * volume^(2/3), the default hull's ratio)")
    gm_longitudinal: float | None = param(
        unit="m", check="positive", doc="longitudinal metacentric height (default: 11 * l_phi, the default hull's ratio)")
    heave_damping: float | None = param(
        unit="N s/m", check="nonnegative", doc="linear heave damping added to the hull's (default: 20 % of critical)")
    pitch_damping: float | None = param(
        unit="N m s", check="nonnegative", doc="linear pitch damping added to the hull's (default: 20 % of critical)")


@dataclass(frozen=True)
class Boat:
    """A whole boat: what a boat file holds."""

    name: str = param(unit="-", check="any", doc="a name for the boat", required=True)
    sail: Sail = param(unit="-", doc="[sail] table", required=True)
    rudder: Rudder = param(unit="-", doc="[rudder] table", required=True)
    keel: Keel = param(unit="-", doc="[keel] table", required=True)
    hull: Hull = param(unit="-", doc="[hull] table", required=True)
    limits: Limits = field(default_factory=Limits, metadata={"unit": "-", "check": "any", "doc": "[limits] table", "required": False})
    six_dof: SixDof = field(default_factory=SixDof, metadata={"unit": "-", "check": "any", "doc": "[six_dof] table", "required": False})


@dataclass(frozen=True)
class Environment:
    """Physical constants: the only place densities and gravity live."""

    rho_air: float = param(1.225, unit="kg/m^3", check="positive", doc="air density")
    rho_water: float = param(1025.0, unit="kg/m^3", check="positive", doc="water density")
    g: float = param(9.81, unit="m/s^2", check="positive", doc="gravity")


@dataclass(frozen=True)
class Wind:
    """Constant true wind; ``direction`` is where it comes FROM, measured like psi (0: North, pi/2: West)."""

    speed: float = param(0.0, unit="m/s", check="nonnegative", doc="true wind speed")
    direction: float = param(0.0, unit="rad", check="any", doc="where the wind comes from, counter-clockwise from North")


@dataclass(frozen=True)
class Current:
    """Constant water current, inertial frame."""

    velocity: tuple[float, float] = param((0.0, 0.0), unit="m/s", check="any", doc="current velocity [north, west]")

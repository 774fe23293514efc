"""A foil that stalls: attached flow below stall, the flat plate of model (11) beyond it.

With ``x = |alpha|`` (rad, the full circle ``alpha in [-pi, pi]``) and the foil's ``c0``, effective aspect
ratio ``AR``, ``cl_max``, span efficiency ``e`` (``oswald``, default 0.9) and ``cd_max`` (default 2.0):

- attached flow: the lift slope of a finite wing ``a = 2 pi AR / (AR + 2)`` (Prandtl's lifting-line theory
  for elliptic loading, ``a = a0 / (1 + a0 / (pi AR))`` with the thin-airfoil slope ``a0 = 2 pi``; Anderson,
  *Fundamentals of Aerodynamics*, ch. 5) and the induced drag ``C_L^2 / (pi e AR)`` (ibid.):
  ``C_L,att = a x (1 - (x / x_s)^6 / 7)``, straight at small angles (slope ``a`` at zero, 94 % of it at
  ``x_s / 2``), rounding off to its maximum ``cl_max`` with a zero slope at the stall angle
  ``x_s = 7 cl_max / (6 a)``, and falling beyond it; ``C_D,att = c0 + C_L,att^2 / (pi e AR)``;
- beyond stall: the high-angle branch of the Viterna-Corrigan model (Viterna and Corrigan, "Fixed pitch
  rotor performance of large horizontal axis wind turbines", NASA CP-2230, 1982, pp. 69-85), leading terms,
  ``C_L,post = (cd_max / 2) sin 2 alpha``, ``C_D,post = c0 + cd_max sin^2 alpha``: model (11) with
  ``c1 = cd_max / 2``, the flat plate, on the whole rest of the circle (the flow from the trailing edge,
  ``|alpha| > pi/2``, is a flat plate's too);
- between them, over ``x_s <= x <= x_s (1 + BLEND)``, ``C = (1 - w) C_att + w C_post`` with the quintic
  smoothstep ``w = 6 t^5 - 15 t^4 + 10 t^3``, ``t = (x / x_s - 1) / BLEND`` (Perlin, "Improving noise", ACM
  Trans. Graphics 21(3), 2002): ``w' = w'' = 0`` at both ends.

``C_L`` is odd and ``C_D`` even in ``alpha``; both have continuous first and second derivatives on the whole
circle (the odd polynomial ``C_L,att`` is smooth through zero), ``C_L'(0) = a``, and the maximum lift is
``cl_max`` at ``x_s`` (the checks at the file boundary keep the flat plate's largest lift ``cd_max / 2``
below ``cl_max``, and stall and blend below 90 deg).
"""

from __future__ import annotations

import math

from ..frames import namespace, traced_once

REQUIRED = ("c0", "aspect_ratio", "cl_max")
DEFAULTS = {"oswald": 0.9, "cd_max": 2.0}

#: Width of the blend from attached flow into the flat plate, as a fraction of the stall angle.
BLEND = 0.3


def _value(foil, name):
    value = getattr(foil, name)
    return DEFAULTS[name] if value is None else value


def lift_slope(aspect_ratio):
    """``a = 2 pi AR / (AR + 2)`` (1/rad), computed as ``2 pi / (1 + 2 / AR)`` so that a huge ``AR`` (the
    section's own slope ``2 pi``) does not overflow."""
    return 2.0 * math.pi / (1.0 + 2.0 / aspect_ratio)


def stall_angle(foil):
    """``x_s = 7 cl_max / (6 a)`` (rad), where ``C_L,att`` peaks at ``cl_max``."""
    return _stall_angle(foil.cl_max, foil.aspect_ratio)


def _stall_angle(cl_max, aspect_ratio):
    """:func:`stall_angle` of the numbers ``cl_max`` and ``aspect_ratio`` (rad)."""
    return 7.0 * cl_max / (6.0 * lift_slope(aspect_ratio))


def coefficients(alpha, foil, direction=None):
    """``(C_D, C_L)`` at ``alpha`` (rad, ``[-pi, pi]``): see the module docstring.  ``direction``:
    ``(cos alpha, sin alpha)`` when the caller has them (the force kernel does), else computed."""
    xp = namespace(alpha)
    cos, sin = (xp.cos(alpha), xp.sin(alpha)) if direction is None else direction
    numbers = (foil.c0, _value(foil, "cd_max"), foil.aspect_ratio, _value(foil, "oswald"), foil.cl_max)
    return traced_once(_kernel, xp)(alpha, cos, sin, *numbers)


def _kernel(alpha, cos, sin, c0, cd_max, aspect, oswald, cl_max):
    """:func:`coefficients` of the foil's numbers, given ``cos alpha`` and ``sin alpha``."""
    xp = namespace(alpha)
    slope, stall = lift_slope(aspect), _stall_angle(cl_max, aspect)
    # the attached branch matters up to the blend's end only: held there, it stays small beyond
    ratio = xp.clip(alpha * (1.0 / stall), -1.0 - BLEND, 1.0 + BLEND)
    square = ratio * ratio
    attached_cl = (slope * stall) * ratio * (1.0 - square * square * square * (1.0 / 7.0))
    t = xp.clip((xp.abs(ratio) - 1.0) * (1.0 / BLEND), 0.0, 1.0)
    w = t * t * t * (10.0 + t * (6.0 * t - 15.0))
    attached_cd = c0 + attached_cl * attached_cl * (1.0 / (math.pi * oswald * aspect))
    cl = (1.0 - w) * attached_cl + w * (cd_max * sin * cos)
    cd = (1.0 - w) * attached_cd + w * (c0 + cd_max * sin * sin)
    return cd, cl


def lift_extremes(foil):
    """``(-x_s, x_s)``: ``C_L`` rises from ``-cl_max`` to ``cl_max`` between the stall angles."""
    stall = stall_angle(foil)
    return -stall, stall


def trim_angles(foil):
    """A smooth model: every 5 deg of the circle."""
    from . import GRID

    return GRID


def problems(foil):
    """``(field, value, expected)`` for each cross-field check that fails."""
    found = []
    oswald, cd_max = _value(foil, "oswald"), _value(foil, "cd_max")
    if not oswald <= 1.0:
        found.append(("oswald", oswald, "a span efficiency in (0, 1] (dimensionless)"))
    end = math.degrees(stall_angle(foil) * (1.0 + BLEND))
    if not end < 90.0:
        found.append(
            (
                "cl_max",
                foil.cl_max,
                f"a number below {foil.cl_max * 90.0 / end!r}: with the lift slope of "
                f"aspect_ratio = {foil.aspect_ratio!r} it stalls at {end / (1.0 + BLEND):.1f} deg, and stall "
                "and blend must end below 90 deg (dimensionless)",
            )
        )
    if not foil.cl_max > 0.5 * cd_max:
        found.append(
            (
                "cl_max",
                foil.cl_max,
                f"a number > cd_max / 2 = {0.5 * cd_max!r}, the flat plate's largest "
                "lift (else nothing stalls) (dimensionless)",
            )
        )
    return found

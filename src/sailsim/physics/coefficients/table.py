"""Tabulated coefficients: ``C_L``, ``C_D`` given at angles of attack, interpolated.

The table is ``table_alpha`` (rad, strictly increasing from -pi to pi: the file boundary extends a table
of 0 to 180 deg by symmetry, ``C_L`` odd and ``C_D`` even), ``table_cl`` and ``table_cd``, each ``(K,)``
(one table) or ``(..., K)`` (one per boat).  Between the angles each coefficient is the piecewise cubic
Hermite interpolant of Fritsch and Carlson ("Monotone piecewise cubic interpolation", SIAM J. Numer. Anal.
17(2), 1980), with the slopes of Fritsch and Butland (a weighted harmonic mean of the two neighbouring
secants, zero where they differ in sign; "A method for constructing local monotone piecewise cubic
interpolants", SIAM J. Sci. Stat. Comput. 5(2), 1984), as in SciPy's ``PchipInterpolator``; the ends
-pi and pi are one angle, so their slopes come from the secants on both sides of it.  The interpolant
passes through the data, has a continuous slope, and neither overshoots nor undershoots it: its local
extremes are the table's, at its angles.
"""

from __future__ import annotations

import math

import numpy as np

from ..frames import namespace, traced_once
from ..memo import by_identity

REQUIRED = ("table_alpha", "table_cl", "table_cd")
DEFAULTS: dict[str, float] = {}

#: Row offset (rad) that separates the tables of different boats in one sorted array: more than 2 pi.
_ROW_OFFSET = 8.0


def slopes(x, y):
    """Fritsch-Butland slopes ``(..., K)`` of the data ``y`` at the increasing angles ``x``, ends periodic."""
    xp = namespace(x, y)
    h = x[..., 1:] - x[..., :-1]
    secant = (y[..., 1:] - y[..., :-1]) / h
    h_left, h_right = xp.concat([h[..., -1:], h], axis=-1), xp.concat([h, h[..., :1]], axis=-1)
    m_left, m_right = xp.concat([secant[..., -1:], secant], axis=-1), xp.concat(
        [secant, secant[..., :1]], axis=-1
    )
    same = m_left * m_right > 0.0
    w1, w2 = 2.0 * h_right + h_left, h_right + 2.0 * h_left
    mean = (w1 + w2) / (w1 / xp.where(same, m_left, 1.0) + w2 / xp.where(same, m_right, 1.0))
    return xp.where(same, mean, 0.0)


def _pieces(x, columns):
    """Per interval ``k`` of ``x`` ``(..., K)``: ``[x_k, 1 / (x_k+1 - x_k)]`` and, for each column, the
    coefficients ``a, b, c, d`` of its cubic ``a + b t + c t^2 + d t^3`` in ``t = (alpha - x_k) / h_k``;
    ``(..., K - 1, 2 + 4 C)``."""
    xp = namespace(x)
    width = x[..., 1:] - x[..., :-1]
    parts = [x[..., :-1], 1.0 / width]
    for y in columns:
        d = slopes(x, y)
        y0, y1, d0, d1 = y[..., :-1], y[..., 1:], width * d[..., :-1], width * d[..., 1:]
        parts += [y0, d0, 3.0 * (y1 - y0) - 2.0 * d0 - d1, 2.0 * (y0 - y1) + d0 + d1]
    return xp.stack(parts, axis=-1)


def _evaluate(alpha, piece):
    """The cubics of the pieces at ``alpha``: ``piece`` the ``2 + 4 C`` parts of :func:`_pieces` of each
    angle's interval, one array each (a list)."""
    t = (alpha - piece[0]) * piece[1]
    return [piece[k] + t * (piece[k + 1] + t * (piece[k + 2] + t * piece[k + 3]))
            for k in range(2, len(piece), 4)]


def interpolate(alpha, x, columns):
    """The interpolants of each ``y`` of ``columns`` (``(..., K)`` each) at ``alpha`` (rad, in
    ``[x_0, x_K-1]``).

    ``x`` and the columns are ``(K,)`` or ``(..., K)`` (broadcast together): their leading axes broadcast
    against ``alpha``'s (right-aligned, as NumPy broadcasts).  The interval of each angle comes from one
    ``searchsorted``: on ``x`` itself, or on the tables of all boats laid end to end, each row shifted by
    a multiple of ``_ROW_OFFSET``.
    """
    xp = namespace(alpha, x)
    x = xp.asarray(x, dtype=xp.float64)
    alpha = xp.asarray(alpha, dtype=xp.float64)
    columns = [xp.asarray(y, dtype=xp.float64) for y in columns]
    table_shape = xp.broadcast_shapes(x.shape, *(y.shape for y in columns))  # angles or values per boat
    x, columns = xp.broadcast_to(x, table_shape), [xp.broadcast_to(y, table_shape) for y in columns]
    count, rows = x.shape[-1], x.shape[:-1]
    if rows:
        shape = xp.broadcast_shapes(rows, alpha.shape)
        row = xp.broadcast_to(xp.reshape(xp.arange(math.prod(rows)), rows), shape)
        alpha = xp.broadcast_to(alpha, shape)
        shifted = x + _ROW_OFFSET * xp.reshape(xp.arange(math.prod(rows), dtype=xp.float64), rows + (1,))
        local = xp.searchsorted(xp.reshape(shifted, (-1,)), alpha + _ROW_OFFSET * row, side="right") - 1
        index = row * (count - 1) + xp.clip(local - row * count, 0, count - 2)
    else:
        index = xp.clip(xp.searchsorted(x, alpha, side="right") - 1, 0, count - 2)
    pieces = xp.reshape(_pieces(x, columns), (-1, 2 + 4 * len(columns)))
    gathered = xp.take(pieces, index, axis=0)
    return _evaluate(alpha, [gathered[..., k] for k in range(2 + 4 * len(columns))])


@by_identity(maxsize=32)
def _shared(x: tuple, cd: tuple, cl: tuple):
    """One table given as tuples (a boat's own, in NumPy): its pieces, and a lookup of its intervals by
    equal buckets of ``alpha`` no wider than its narrowest interval (so that each meets at most two):
    ``(pieces (K - 1, 10), the same as one array per coefficient, the first interval of each bucket, the
    angle that ends it, x_0, 1 / the buckets' width)``."""
    x = np.asarray(x, dtype=np.float64)
    pieces = _pieces(x, (np.asarray(cd, dtype=np.float64), np.asarray(cl, dtype=np.float64)))
    buckets = int(math.ceil((x[-1] - x[0]) / np.min(np.diff(x)))) + 1
    width = (x[-1] - x[0]) / buckets
    first = np.clip(np.searchsorted(x, x[0] + width * np.arange(buckets), side="right") - 1, 0, len(x) - 2)
    return pieces, [np.ascontiguousarray(p) for p in pieces.T], first, x[first + 1], float(x[0]), 1.0 / width


def _looked_up(alpha, xp, rows, columns, first, bound, x0: float, inverse: float):
    """``(C_D, C_L)`` at ``alpha`` (rad) of NumPy or JAX in a table of :func:`_shared` (the same numbers as
    :func:`interpolate`'s, without a search): NumPy gathers each coefficient (contiguous arrays), JAX the
    pieces' rows (a few operations to compile), clamped."""
    alpha = xp.asarray(alpha, dtype=xp.float64)
    if xp is np:
        bucket = np.minimum(((alpha - x0) * inverse).astype(np.intp), len(first) - 1)
        index = np.minimum(first[bucket] + (alpha >= bound[bucket]), len(columns[0]) - 1)
        piece = [p[index] for p in columns]
    else:
        bucket = xp.astype((alpha - x0) * inverse, xp.int32)
        index = xp.take(first, bucket, mode="clip") + xp.astype(alpha >= xp.take(bound, bucket, mode="clip"),
                                                                 xp.int32)
        rows = xp.take(rows, index, axis=0, mode="clip")
        piece = [rows[..., k] for k in range(rows.shape[-1])]
    cd, cl = _evaluate(alpha, piece)
    return cd, cl


def coefficients(alpha, foil, direction=None):
    """``(C_D, C_L)`` interpolated in ``foil``'s table at ``alpha`` (rad, ``[-pi, pi]``; ``direction``
    unused).

    A table of tuples (one boat's, or all boats' when they share it) at NumPy or JAX angles finds its
    intervals by the buckets of :func:`_shared`; tables per boat, and the straight-line tracers, by
    :func:`interpolate`'s search."""
    tables = (foil.table_alpha, foil.table_cd, foil.table_cl)
    xp = namespace(alpha, foil.table_alpha)
    numpy = xp is np and (type(alpha) is np.ndarray or isinstance(alpha, float))
    if all(isinstance(t, tuple) for t in tables) and (numpy or getattr(xp, "__name__", "") == "jax.numpy"):
        return _looked_up(alpha, xp, *_shared(*tables))
    tables = [xp.asarray(t, dtype=xp.float64) for t in tables]  # arrays: tuples would be a jit's scalars
    cd, cl = traced_once(interpolate, xp)(alpha, tables[0], (tables[1], tables[2]))
    return cd, cl


def _first(mask, values):
    """``values`` at the first true entry of ``mask`` along the last axis (one exists)."""
    xp = namespace(mask, values)
    index = xp.argmax(xp.astype(mask, xp.int8), axis=-1)
    return xp.take_along_axis(values, index[..., None], axis=-1)[..., 0]


def lift_extremes(foil):
    """The first table angle of a local maximum of ``C_L`` in ``(0, pi/2]``, and of a local minimum in
    ``[-pi/2, 0)``; the last angle on that side within ``pi/2`` when ``C_L`` is monotone up to it."""
    xp = namespace(foil.table_alpha, foil.table_cl)
    x = xp.asarray(foil.table_alpha, dtype=xp.float64)
    cl = xp.asarray(foil.table_cl, dtype=xp.float64)
    x, cl = xp.broadcast_arrays(x, cl)
    half = math.pi / 2.0
    x_next, cl_next = x[..., 1:], cl[..., 1:]
    peak = (x[..., :-1] > 0.0) & (x[..., :-1] <= half) & ((cl_next <= cl[..., :-1]) | (x_next > half))
    x_prev, cl_prev = x[..., :-1], cl[..., :-1]
    low = x[..., 1:]
    trough = (low < 0.0) & (low >= -half) & ((cl_prev >= cl[..., 1:]) | (x_prev < -half))
    # the trough nearest 0: the last true entry, the first of the reversed arrays
    return _first(xp.flip(trough, axis=-1), xp.flip(low, axis=-1)), _first(peak, x[..., :-1])


def trim_angles(foil):
    """The table's own angles (shared by the boats: the first row of a per-boat table; its local extremes
    lie at them)."""
    xp = namespace(foil.table_alpha)
    angles = xp.asarray(foil.table_alpha, dtype=xp.float64)
    return xp.reshape(angles, (-1, angles.shape[-1]))[0] if angles.ndim > 1 else angles


def problems(foil):
    """The table itself is checked where it is read (:mod:`sailsim.io_foils`)."""
    return []

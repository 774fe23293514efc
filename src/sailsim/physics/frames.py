"""Frames and small vector algebra, batch-first, by components (a struct of arrays).

A vector is a :class:`Vector` of its three components, each a float or an array of the batch shape
``(...)`` of any array-API namespace; a matrix (a rotation) is a :class:`Vector` of its three rows.
Kernels compute on the components as one would by hand: no ``(..., 3)`` arrays are stacked or sliced,
and a component that is the number ``0.0`` (a 3-DOF boat's heave, its roll and pitch rates, still water)
is a structural zero that the operators skip, as ``1.0`` in a product: the generic code does only the
arithmetic that the boat's degrees of freedom need.  At the boundaries (states, wind and current given
as ``(..., 3)`` arrays) :func:`vector` splits an array into components and :meth:`Vector.array` or
:func:`stack` makes one again.

Inertial frame North-West-Up, body frame at G (x forward, y to port, z up); ``R`` maps body
coordinates to inertial ones, ``x^I = R x^B`` (the paper's ``R = R^I_B``, section 2).
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "namespace", "stack", "Vector", "vector", "matrix", "E1", "E2", "E3", "ZERO", "dot", "cross", "norm",
    "horizontal_norm", "skew", "rot_x", "rot_y", "rot_z", "euler_zyx", "matmul", "to_body", "to_inertial",
    "foil_axes", "wrap_angle", "wind_velocity", "direction_from", "yawed",
]

_NUMBERS = frozenset((float, int, np.float64))
_new = tuple.__new__


def namespace(*arrays):
    """The array namespace of the first array that has one (NumPy for floats and lists)."""
    for a in arrays:
        if type(a) is np.ndarray:
            return np
        if hasattr(a, "__array_namespace__") and not isinstance(a, np.generic):
            return a.__array_namespace__()
    return np


def traced_once(function, xp):
    """``function`` (pure, of arrays) for the namespace ``xp``: under JAX jitted, so that a trace that calls
    it many times (a foil's coefficients in the sail trim's search) traces and lowers it once per shape of
    its arguments (XLA inlines the call: the same operations); itself elsewhere."""
    return _jitted(function) if getattr(xp, "__name__", "") == "jax.numpy" else function


@functools.cache
def _jitted(function):
    import jax

    return jax.jit(function)


# Arithmetic on components that skips the structural zeros and ones (numbers, not arrays): written out
# without helper calls, as the engines call them thousands of times a step.

def _add(a, b):
    if type(a) in _NUMBERS and a == 0.0:
        return b
    if type(b) in _NUMBERS and b == 0.0:
        return a
    return a + b


def _sub(a, b):
    if type(b) in _NUMBERS and b == 0.0:
        return a
    if type(a) in _NUMBERS and a == 0.0:
        return -b
    return a - b


def _mul(a, b):
    if type(a) in _NUMBERS:
        if a == 0.0:
            return 0.0
        if a == 1.0:
            return b
    if type(b) in _NUMBERS:
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
    return a * b


def _div(a, b):
    if type(a) in _NUMBERS and a == 0.0:
        return 0.0
    if type(b) in _NUMBERS and b == 1.0:
        return a
    return a / b


def _neg(a):
    return 0.0 if type(a) in _NUMBERS and a == 0.0 else -a


class Vector(NamedTuple):
    """A vector by its components ``x, y, z`` (module docstring), or a matrix by its rows.

    ``+``, ``-``, unary ``-`` and ``abs`` act on components; ``*`` and ``/`` take a scalar (a float or a
    batch array) or a :class:`Vector` (component by component, as ``diag(a) b``).
    """

    x: Any
    y: Any
    z: Any

    __array_ufunc__ = None  # NumPy arrays and scalars defer to Vector's operators

    # the operators build their results with tuple.__new__ and unpack their operands: a third of the
    # cost of Vector(a.x, ...) and attribute access, which the engines pay thousands of times a step

    def __add__(self, other):
        x, y, z = self
        a, b, c = other
        return _new(Vector, (_add(x, a), _add(y, b), _add(z, c)))

    def __sub__(self, other):
        x, y, z = self
        a, b, c = other
        return _new(Vector, (_sub(x, a), _sub(y, b), _sub(z, c)))

    def __neg__(self):
        x, y, z = self
        return _new(Vector, (_neg(x), _neg(y), _neg(z)))

    def __abs__(self):
        x, y, z = self
        return _new(Vector, (abs(x), abs(y), abs(z)))

    def __mul__(self, other):
        x, y, z = self
        if isinstance(other, Vector):
            a, b, c = other
            return _new(Vector, (_mul(x, a), _mul(y, b), _mul(z, c)))
        return _new(Vector, (_mul(x, other), _mul(y, other), _mul(z, other)))

    __rmul__ = __mul__

    def __truediv__(self, other):
        x, y, z = self
        if isinstance(other, Vector):
            a, b, c = other
            return _new(Vector, (_div(x, a), _div(y, b), _div(z, c)))
        return _new(Vector, (_div(x, other), _div(y, other), _div(z, other)))

    def array(self):
        """The ``(..., 3)`` array of a vector (``(..., 3, 3)`` of a matrix, rows first)."""
        if isinstance(self.x, Vector):
            rows = [row.array() for row in self]
            xp = namespace(*rows)
            return xp.stack(xp.broadcast_arrays(*rows), axis=-2)
        return stack(list(self))


def vector(a) -> Vector:
    """``a`` as a :class:`Vector`: a Vector itself, a sequence of three components, or the last axis of an
    ``(..., 3)`` array."""
    if isinstance(a, Vector):
        return a
    if isinstance(a, (tuple, list)):
        return Vector(*a)
    return Vector(a[..., 0], a[..., 1], a[..., 2])


def matrix(a) -> Vector:
    """A matrix as a :class:`Vector` of its rows: a Vector itself, or an ``(..., 3, 3)`` array."""
    return a if isinstance(a, Vector) else Vector(*(vector(a[..., i, :]) for i in range(3)))


def stack(components):
    """Components (floats or broadcastable arrays, one namespace) stacked on a new last axis, as
    ``xp.stack(..., axis=-1)``; for NumPy each component stays contiguous (``v[..., k]`` a plain array)."""
    xp = namespace(*components)
    if xp is not np:
        return xp.stack(xp.broadcast_arrays(*components), axis=-1)
    shapes = [np.shape(a) for a in components]
    shape = shapes[0]
    if any(s != shape for s in shapes):
        shape = np.broadcast_shapes(*shapes)
    out = np.empty((len(components),) + shape)
    for i, a in enumerate(components):
        out[i] = a
    return out.transpose(tuple(range(1, len(shape) + 1)) + (0,))


#: Unit vectors e_1, e_2, e_3 and the zero vector.
E1, E2, E3, ZERO = Vector(1.0, 0.0, 0.0), Vector(0.0, 1.0, 0.0), Vector(0.0, 0.0, 1.0), Vector(0.0, 0.0, 0.0)


def dot(a: Vector, b: Vector):
    """Scalar product ``a . b``."""
    a1, a2, a3 = a
    b1, b2, b3 = b
    return _add(_add(_mul(a1, b1), _mul(a2, b2)), _mul(a3, b3))


def cross(a: Vector, b: Vector) -> Vector:
    """Cross product ``a x b``."""
    a1, a2, a3 = a
    b1, b2, b3 = b
    return _new(Vector, (_sub(_mul(a2, b3), _mul(a3, b2)), _sub(_mul(a3, b1), _mul(a1, b3)),
                         _sub(_mul(a1, b2), _mul(a2, b1))))


def norm(a: Vector):
    """Euclidean norm ``|a|``."""
    square = dot(a, a)
    return namespace(square).sqrt(square)


def horizontal_norm(a: Vector):
    """``sqrt(a_x^2 + a_y^2)``: the norm of an inertial vector's horizontal part."""
    square = _add(_mul(a.x, a.x), _mul(a.y, a.y))
    return namespace(square).sqrt(square)


def skew(x: Vector) -> Vector:
    """The skew-symmetric matrix ``x_x`` with ``x_x y = x cross y`` (section 2), by rows."""
    return Vector(Vector(0.0, _neg(x.z), x.y), Vector(x.z, 0.0, _neg(x.x)), Vector(_neg(x.y), x.x, 0.0))


def _cos_sin(angle):
    xp = namespace(angle)
    angle = xp.asarray(angle, dtype=xp.float64)
    return xp.cos(angle), xp.sin(angle)


def rot_x(phi) -> Vector:
    """Roll rotation ``R_phi`` of section 3.2.2, by rows."""
    c, s = _cos_sin(phi)
    return Vector(E1, Vector(0.0, c, -s), Vector(0.0, s, c))


def rot_y(theta) -> Vector:
    """Pitch rotation about the body y axis (positive: bow down), by rows."""
    c, s = _cos_sin(theta)
    return Vector(Vector(c, 0.0, s), E2, Vector(-s, 0.0, c))


def rot_z(psi) -> Vector:
    """Yaw rotation ``R_psi`` of section 3.2.2, by rows."""
    c, s = _cos_sin(psi)
    return Vector(Vector(c, -s, 0.0), Vector(s, c, 0.0), E3)


def to_body(R: Vector, x: Vector) -> Vector:
    """Body coordinates ``R^T x^I`` of an inertial vector: the rows of ``R`` weighted by ``x``'s
    components."""
    (r1, r2, r3), (x1, x2, x3) = matrix(R), vector(x)
    return r1 * x1 + r2 * x2 + r3 * x3


def to_inertial(R: Vector, x: Vector) -> Vector:
    """Inertial coordinates ``R x^B`` of a body vector."""
    (r1, r2, r3), x = matrix(R), vector(x)
    return _new(Vector, (dot(r1, x), dot(r2, x), dot(r3, x)))


def matmul(A: Vector, B: Vector) -> Vector:
    """The product ``A B`` of two matrices (by rows): row ``i`` is ``B^T a_i``."""
    return Vector(*(to_body(B, row) for row in A))


def euler_zyx(phi, theta, psi) -> Vector:
    """``R = R_psi R_theta R_phi`` (roll, pitch, yaw; reduces to ``R_psi R_phi`` of 3.2.2 at theta = 0)."""
    return matmul(matmul(rot_z(psi), rot_y(theta)), rot_x(phi))


def foil_axes(delta):
    """Body coordinates of a foil frame's ``i`` and ``j`` axes, rotated by ``delta`` about z (rad)."""
    c, s = _cos_sin(delta)
    return Vector(c, s, 0.0), Vector(-s, c, 0.0)


def wrap_angle(angle):
    """Angle wrapped to ``[-pi, pi)`` (rad)."""
    xp = namespace(angle)
    return (xp.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def wind_velocity(speed, direction):
    """True wind velocity, inertial frame, ``(..., 3)``: ``v_w = -speed (cos direction, sin direction, 0)``.

    ``direction`` is where the wind comes FROM, measured like psi (design.md section 2).
    """
    if type(speed) is float and type(direction) is float:
        return np.array([-speed * math.cos(direction), -speed * math.sin(direction), 0.0])
    xp = namespace(speed, direction)
    speed = xp.asarray(speed, dtype=xp.float64)
    direction = xp.asarray(direction, dtype=xp.float64)
    return stack([-speed * xp.cos(direction), -speed * xp.sin(direction), xp.zeros_like(speed * direction)])


def direction_from(velocity):
    """Where a horizontal flow of inertial velocity (a :class:`Vector` or ``(..., 3)``) comes FROM, measured
    like psi (rad): the inverse of :func:`wind_velocity`'s direction."""
    velocity = vector(velocity)
    return namespace(velocity.x, velocity.y).atan2(_neg(velocity.y), _neg(velocity.x))


def yawed(psi, vector_inertial):
    """The horizontal components ``(forward, to port)`` of an inertial vector (a :class:`Vector` or
    ``(..., 3)``) in the yawed, un-heeled frame ``R_psi``: for the velocity of G, the paper's
    ``V_long, V_lat`` (3.2.2)."""
    c, s = _cos_sin(psi)
    x, y, _ = vector(vector_inertial)
    return _add(_mul(c, x), _mul(s, y)), _sub(_mul(c, y), _mul(s, x))

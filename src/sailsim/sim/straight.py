"""Straight-line compilation of one boat's closed loop: the scipy path without the array overhead.

On one boat the generic kernels spend their time on Python calls and one-element NumPy arrays: about
1,000 calls and 300 array operations per evaluation of the dynamics, for a few hundred additions,
multiplications and elementary functions of floats.  :func:`straight` runs a pure function once on
symbolic arrays (:class:`SymArray`, an array namespace of its own, as ``jax.jit`` traces with its
tracers), records each operation on the values, and writes the record out as one Python function of
floats (``math`` for the elementary functions, every number of the boat, the environment and the
controller a constant of it, the operations that feed no output left out).  It computes what the generic
code computes, operation by operation, in IEEE double precision; only the elementary functions are the C
library's instead of NumPy's.

Where the trace cannot be made (Python control flow on a value, ``if x > 0`` rather than ``where``; an
array operation without a straight-line form; a state that is not a tree of arrays and numbers) or a
value leaves Python's float arithmetic (a division by zero, the square root of a negative number, an
overflow: NumPy would give an infinity or a NaN), the caller runs the generic code instead
(:class:`StraightLoop`), which gives the same numbers.
"""

from __future__ import annotations

import bisect
import copy
import math
import re
import threading
from collections import OrderedDict
from typing import NamedTuple

import numpy as np

from ..control.interface import Command, check_command
from .core import FlowsAt

__all__ = ["TraceError", "SymArray", "NAMESPACE", "straight", "compiled", "shared", "StraightLoop"]


class TraceError(TypeError):
    """A value was asked to decide Python control flow, or an operation has no straight-line form."""


class _Var:
    """One recorded value: its name in the generated code and its kind ("f" float, "i" integer, "b" bool)."""

    __slots__ = ("name", "kind")

    def __init__(self, name: str, kind: str):
        self.name, self.kind = name, kind


#: Caches and the state of a trace, left out of the keys of stored JAX programs (:mod:`sailsim.sim.programs`).
_MEMOS = ("_TAPE", "_TABLES", "_TABLE_NAMES", "_FORMS", "_SEEN", "_NEGATED", "_SHARED")
_TAPE: list = []  # the operations being recorded: (name, expression, names it reads)
_TABLES: dict = {}  # the constant tables the recorded operations read, by name
_TABLE_NAMES: dict = {}  # the same, name by table
_RECORDING = threading.Lock()  # one trace at a time (threads of a Dask worker run cases side by side)


def _code(x) -> str:
    """The source of an operand: a recorded value's name or a constant."""
    if type(x) is _Var:
        return x.name
    if isinstance(x, (bool, np.bool_)):
        return "True" if x else "False"
    if isinstance(x, (int, np.integer)):
        return f"({int(x)})"
    value = float(x)
    if value != value:
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "(-inf)"
    return repr(value) if value >= 0 else f"({value!r})"


def _kind(x) -> str:
    if type(x) is _Var:
        return x.kind
    if isinstance(x, (bool, np.bool_)):
        return "b"
    return "i" if isinstance(x, (int, np.integer)) else "f"


#: The most operations a trace of one boat may record: beyond, the generic code runs.  Straight-line code
#: costs about 50 ns an operation; a loop that long searches a grid one angle at a time (a foil's full
#: numeric trim, :func:`sailsim.control.allocation.search`: some 20,000 operations), which the generic code
#: does in a few NumPy operations on the whole grid, and its trace and compilation (1 s) are not paid
#: back.  A stall or table foil's trim and rudder inverse are look-ups: its Fig. 4 loop traces to 700 to
#: 800 operations and runs about 10 times as fast as the generic code.
MOST_OPERATIONS = 10_000
#: While :mod:`sailsim.sim.columns` records: the NumPy form of each template whose Python form is not one;
#: and the most operations the record in progress may hold.
_FORMS: dict = {}
_LIMIT = [MOST_OPERATIONS]


_SEEN: dict = {}  # the recorded operations by expression: one computed again is the value recorded


def _reset() -> None:
    """An empty record: no operations, tables or expressions seen."""
    del _TAPE[:]
    _TABLES.clear()
    _TABLE_NAMES.clear()
    _SEEN.clear()
    _NEGATED.clear()


def _emit(kind: str, template: str, *operands) -> _Var:
    expression = _FORMS.get(template, template).format(*map(_code, operands))
    known = _SEEN.get((kind, expression))
    if known is not None:
        return known
    if len(_TAPE) >= _LIMIT[0]:
        raise TraceError(f"more than {_LIMIT[0]} operations")
    name = f"v{len(_TAPE)}"
    _TAPE.append((name, expression, [o.name for o in operands if type(o) is _Var]))
    _SEEN[kind, expression] = value = _Var(name, kind)
    return value


def _element(template: str, fold, kind=None):
    """An element-wise operation: ``fold`` (NumPy's, on numbers) where no operand is recorded, else the
    recorded ``template``; ``kind`` of the result, by default "f" ("i" where every operand is an integer
    or a bool)."""

    def element(*operands):
        if not any(type(o) is _Var for o in operands):
            with np.errstate(all="ignore"):
                return fold(*operands)
        result = kind or ("i" if all(_kind(o) in "ib" for o in operands) else "f")
        return _emit(result, template, *operands)

    return np.frompyfunc(element, len(_arguments(template)), 1)


def _arguments(template: str) -> set:
    return {part.split("}")[0] for part in template.split("{")[1:]}


def _power(a, b):
    """``a ** b`` as NumPy computes it on arrays: squares, square roots and reciprocals by their operations
    (``(-0.0) ** 0.5`` is -0.0), other powers by ``pow``."""
    if type(b) is not _Var and type(a) is _Var and float(b) in (2.0, 0.5, -1.0):
        return _emit("f" if float(b) != 2.0 else a.kind, {2.0: "{0} * {0}", 0.5: "_sqrt({0})",
                                                           -1.0: "1.0 / {0}"}[float(b)], a)
    if type(a) is not _Var and type(b) is not _Var:
        with np.errstate(all="ignore"):
            return np.power(np.float64(a), np.float64(b))
    return _emit("f", "_pow({0}, {1})", a, b)


def _invert(a):
    if type(a) is not _Var:
        return np.invert(a)
    return _emit("b", "not {0}", a) if a.kind == "b" else _emit("i", "~{0}", a)


def _bitwise(symbol: str, fold):
    def element(a, b):
        if type(a) is not _Var and type(b) is not _Var:
            return fold(a, b)
        return _emit("b" if _kind(a) == _kind(b) == "b" else "i", "{0} " + symbol + " {1}", a, b)

    return np.frompyfunc(element, 2, 1)


_PLUS = _element("{0} + {1}", np.add)
_MINUS = _element("{0} - {1}", np.subtract)
_NEGATE = _element("-{0}", np.negative)
_NEGATED: dict = {}  # the name of a recorded negation of a float -> the value negated


def _negative(a):
    out = _NEGATE(a)
    if type(out) is _Var and type(a) is _Var and a.kind == "f":
        _NEGATED[out.name] = a
    return out


def _negated(x, other):
    """What the recorded float ``x`` negates, where ``other`` is a float too, else None."""
    return _NEGATED.get(x.name) if type(x) is _Var and _kind(other) == "f" else None


def _add(a, b):
    """``a + b``; ``a + (-x)`` and ``(-x) + a`` as ``a - x``, the same number (IEEE 754 defines the
    difference so, and addition commutes)."""
    if (x := _negated(b, a)) is not None:
        return _MINUS(a, x)
    if (x := _negated(a, b)) is not None:
        return _MINUS(b, x)
    return _PLUS(a, b)


def _subtract(a, b):
    """``a - b``; ``a - (-x)`` as ``a + x``, the same number."""
    if (x := _negated(b, a)) is not None:
        return _PLUS(a, x)
    return _MINUS(a, b)


_ADD = np.frompyfunc(_add, 2, 1)
_SUB = np.frompyfunc(_subtract, 2, 1)
_MUL = _element("{0} * {1}", np.multiply)
_DIV = _element("{0} / {1}", np.true_divide, "f")
_REMAINDER = _element("{0} % {1}", np.remainder)


def _modulo(a, b):
    """``a % b``; an integer's remainder of 1 or -1 is 0 (a sampled controller's count every sample)."""
    if type(a) is _Var and a.kind in "ib" and type(b) is not _Var and _kind(b) == "i" and abs(int(b)) == 1:
        return 0
    return _REMAINDER(a, b)


_MOD = np.frompyfunc(_modulo, 2, 1)
_POW = np.frompyfunc(_power, 2, 1)
_NEG = np.frompyfunc(_negative, 1, 1)
_ABS = _element("abs({0})", np.abs)
_INVERT = np.frompyfunc(_invert, 1, 1)
_AND, _OR, _XOR = (_bitwise(s, f) for s, f in (("&", np.bitwise_and), ("|", np.bitwise_or),
                                               ("^", np.bitwise_xor)))
_COMPARE = {name: _element("{0} " + symbol + " {1}", fold, "b") for name, symbol, fold in (
    ("lt", "<", np.less), ("le", "<=", np.less_equal), ("gt", ">", np.greater),
    ("ge", ">=", np.greater_equal), ("eq", "==", np.equal), ("ne", "!=", np.not_equal))}


def _where_element(condition, a, b):
    if type(condition) is not _Var:
        return a if condition else b
    if a is b or (type(a) is type(b) and type(a) is not _Var and _code(a) == _code(b)):
        return a  # the same either way (a held value that a sample did not change)
    kinds = {_kind(a), _kind(b)}
    return _emit("b" if kinds == {"b"} else "i" if kinds <= {"b", "i"} else "f", "{1} if {0} else {2}",
                 condition, a, b)


_WHERE = np.frompyfunc(_where_element, 3, 1)
_BETTER = _element("{0} > {1} or ({0} != {0} and {1} == {1})", lambda a, b: a > b or (a != a and b == b), "b")
_MAXIMUM = _element("{0} if {0} > {1} or {0} != {0} else {1}", np.maximum)  # NaN wins, as in NumPy
_MINIMUM = _element("{0} if {0} < {1} or {0} != {0} else {1}", np.minimum)
_UNARY = {name: _element(f"_{name}({{0}})", fold) for name, fold in (
    ("sqrt", np.sqrt), ("sin", np.sin), ("cos", np.cos), ("tan", np.tan), ("asin", np.arcsin),
    ("acos", np.arccos), ("atan", np.arctan), ("exp", np.exp), ("log", np.log), ("tanh", np.tanh))}
_ATAN2 = _element("_atan2({0}, {1})", np.arctan2)
_HYPOT = _element("_hypot({0}, {1})", np.hypot)
_COPYSIGN = _element("_copysign({0}, {1})", np.copysign)
_ISFINITE = _element("_isfinite({0})", np.isfinite, "b")
_ISNAN = _element("_isnan({0})", np.isnan, "b")
_FLOAT = _element("float({0})", np.float64, "f")
_TO_BOOL = _element("bool({0})", np.bool_, "b")
_TO_INT = _element("int({0})", np.int64, "i")
_NONZERO = _element("1 if {0} else 0", lambda a: int(bool(a)), "i")

#: What the generated code calls: Python's floats and the C library's functions.
_GLOBALS = {"inf": math.inf, "nan": math.nan, "_pow": math.pow, "_atan2": math.atan2, "_hypot": math.hypot,
            "_copysign": math.copysign, "_isfinite": math.isfinite, "_isnan": math.isnan,
            "_bisect_left": bisect.bisect_left, "_bisect_right": bisect.bisect_right,
            **{f"_{name}": getattr(math, name) for name in _UNARY}}


def _cells(x):
    """The object array (or number, or numeric array) an operand stands for."""
    if type(x) is SymArray:
        return x.cells
    if isinstance(x, np.unsignedinteger) or (isinstance(x, np.ndarray) and x.dtype.kind == "u"):
        raise TraceError("unsigned integers wrap around, Python's do not")
    if isinstance(x, (np.ndarray, int, float, bool, np.generic)):
        return x
    raise TraceError(f"no straight-line form for an operand of type {type(x).__name__}")


def _wrap(result):
    return SymArray(result if isinstance(result, np.ndarray) else np.array(result, dtype=object))


def _apply(ufunc, *operands) -> SymArray:
    return _wrap(ufunc(*map(_cells, operands)))


def _table(values) -> str:
    """The name of a constant tuple of ``values`` (a numeric array, or numbers) for the generated code (one
    per table: the foils' tables are gathered at every stage)."""
    if isinstance(values, np.ndarray) and values.dtype != object:
        table = tuple(values.tolist())
    else:
        table = tuple(float(v) if isinstance(v, (float, np.floating)) else v for v in values)
    name = _TABLE_NAMES.get(table)
    if name is None:
        name = _TABLE_NAMES[table] = f"_t{len(_TABLES)}"
        _TABLES[name] = table
    return name


def _pick(index, column):
    """``column[index]`` (a 1-D array of cells) at a recorded or constant integer ``index``."""
    if type(index) is not _Var:
        return column[int(index)]
    if column.dtype != object:  # a constant table's
        return _emit("b" if column.dtype == bool else "f", _table(column) + "[{0}]", index)
    if not any(type(c) is _Var for c in column):
        return _emit("b" if all(_kind(c) == "b" for c in column) else "f", _table(column.tolist()) + "[{0}]",
                     index)
    last = f"{{{len(column)}}}"
    if _FORMS:  # NumPy: nested where
        choices = "".join(f"_where({{0}} == {k}, {{{k + 1}}}, " for k in range(len(column) - 1))
        template = choices + last + ")" * (len(column) - 1)
    else:
        choices = "".join(f"{{{k + 1}}} if {{0}} == {k} else " for k in range(len(column) - 1))
        template = choices + last
    kinds = {_kind(c) for c in column}
    return _emit("b" if kinds == {"b"} else "f", template, index, *column)


def _argmax(row):
    """The index of the first largest cell of ``row`` (1-D), a NaN the largest (as NumPy's argmax)."""
    best, index = row[0], 0
    for k in range(1, len(row)):
        better = _BETTER(row[k], best)
        index, best = _WHERE(better, k, index), _WHERE(better, row[k], best)
    return index


def _searchsorted(values: list, side: str):
    """The element-wise ``searchsorted`` of a constant sorted ``values``: ``bisect`` in the generated code."""
    name, search = _table(values), getattr(bisect, f"bisect_{side}")

    def element(v):
        return _emit("i", f"_bisect_{side}({name}, {{0}})", v) if type(v) is _Var else search(values, v)

    return np.frompyfunc(element, 1, 1)


def _matmul(a, b) -> SymArray:
    """``a @ b`` as sums of products, in the order of the shared axis (BLAS may add in another order)."""
    a, b = np.asarray(_cells(a)), np.asarray(_cells(b))
    if b.ndim == 1:
        return _wrap(_ADD.reduce(_MUL(a, b), axis=-1))
    if a.ndim == 1:
        return _wrap(_ADD.reduce(_MUL(a[:, None], b), axis=-2))
    return _wrap(_ADD.reduce(_MUL(a[..., :, :, None], b[..., None, :, :]), axis=-2))


def _binary(ufunc):
    """A binary operator of :class:`SymArray` and its reflection (``other op self``)."""
    return (lambda self, other: _apply(ufunc, self, other)), (lambda self, other: _apply(ufunc, other, self))


class SymArray:
    """An array of recorded values (and constants), as the kernels see it: the arithmetic, comparison and
    indexing of an array; its namespace (:data:`NAMESPACE`) has the functions the kernels call.  A value
    never becomes a Python bool or float: that raises :class:`TraceError`."""

    __slots__ = ("cells",)
    __array_ufunc__ = None  # NumPy arrays and scalars defer to these operators

    def __init__(self, cells: np.ndarray):
        self.cells = cells

    def __array_namespace__(self, api_version=None):
        return NAMESPACE

    shape = property(lambda self: self.cells.shape)
    ndim = property(lambda self: self.cells.ndim)
    size = property(lambda self: self.cells.size)
    T = property(lambda self: SymArray(self.cells.T))

    @property
    def dtype(self):
        """bool where every cell is a bool, int64 where every one is an integer or a bool, else float64."""
        kinds = {_kind(c) for c in self.cells.flat}
        return np.dtype(bool if kinds <= {"b"} else np.int64 if kinds <= {"b", "i"} else np.float64)

    def __len__(self):
        return len(self.cells)

    def __getitem__(self, key):
        keys = key if isinstance(key, tuple) else (key,)
        if any(type(k) is SymArray for k in keys):
            raise TraceError("an index that is a traced value")
        return _wrap(self.cells[key])

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def _refuse(self, *_):
        raise TraceError("a traced value used as a Python bool, number or NumPy array")

    __bool__ = __float__ = __int__ = __index__ = __array__ = _refuse

    __add__, __radd__ = _binary(_ADD)
    __sub__, __rsub__ = _binary(_SUB)
    __mul__, __rmul__ = _binary(_MUL)
    __truediv__, __rtruediv__ = _binary(_DIV)
    __mod__, __rmod__ = _binary(_MOD)
    __pow__, __rpow__ = _binary(_POW)
    __and__, __rand__ = _binary(_AND)
    __or__, __ror__ = _binary(_OR)
    __xor__, __rxor__ = _binary(_XOR)
    __lt__, __gt__ = _binary(_COMPARE["lt"])  # a < b is b > a reflected
    __le__, __ge__ = _binary(_COMPARE["le"])
    __eq__, __ne__ = (_binary(_COMPARE[name])[0] for name in ("eq", "ne"))
    __matmul__ = lambda self, other: _matmul(self, other)  # noqa: E731
    __rmatmul__ = lambda self, other: _matmul(other, self)  # noqa: E731
    __neg__ = lambda self: _apply(_NEG, self)  # noqa: E731
    __pos__ = lambda self: self  # noqa: E731
    __abs__ = lambda self: _apply(_ABS, self)  # noqa: E731
    __invert__ = lambda self: _apply(_INVERT, self)  # noqa: E731
    __hash__ = object.__hash__


def _traced(*arrays) -> bool:
    return any(type(a) is SymArray for a in arrays)


def _empty(x: SymArray, axis) -> bool:
    """Whether a reduction of ``x`` along ``axis`` (all of it for None) adds nothing: then zeros."""
    return x.size == 0 if axis is None else x.shape[axis] == 0


class _Namespace:
    """The array namespace of :class:`SymArray`: what the kernels call, element-wise ops recorded, shape ops
    on the arrays of cells; an operand that holds no recorded value is left to NumPy."""

    __name__ = "sailsim.sim.straight"
    float64, int64, uint64, int8, bool = np.float64, np.int64, np.uint64, np.int8, np.bool_
    inf, nan, pi, e = math.inf, math.nan, math.pi, math.e
    zeros, ones, full, empty, arange = np.zeros, np.ones, np.full, np.empty, np.arange
    broadcast_shapes = staticmethod(np.broadcast_shapes)

    def __getattr__(self, name):
        raise TraceError(f"no straight-line form for xp.{name}")

    @staticmethod
    def asarray(x, dtype=None, copy=None):
        if type(x) is SymArray:
            return x
        if isinstance(x, (list, tuple)) and any(type(a) is SymArray for a in x):
            return _wrap(np.array([_cells(a) for a in x], dtype=object))
        return np.asarray(x, dtype=dtype)

    @staticmethod
    def astype(x, dtype):
        if type(x) is not SymArray:
            return np.astype(np.asarray(x), dtype)
        if np.dtype(dtype).kind == "f":
            return _apply(_FLOAT, x)
        if np.dtype(dtype).kind == "b":
            return _apply(_TO_BOOL, x)
        if np.dtype(dtype).kind == "i":
            return _apply(_TO_INT, x)
        raise TraceError(f"no straight-line form for astype to {np.dtype(dtype)}")

    @staticmethod
    def zeros_like(x, dtype=None):
        return np.zeros(np.shape(_cells(x)), dtype=dtype)

    @staticmethod
    def ones_like(x, dtype=None):
        return np.ones(np.shape(_cells(x)), dtype=dtype)

    @staticmethod
    def broadcast_to(x, shape):
        return _wrap(np.broadcast_to(_cells(x), shape)) if _traced(x) else np.broadcast_to(x, shape)

    @staticmethod
    def broadcast_arrays(*arrays):
        cells = np.broadcast_arrays(*(np.asarray(_cells(a)) for a in arrays))
        return [_wrap(c) if _traced(a) else c for a, c in zip(arrays, cells)]

    @staticmethod
    def stack(arrays, axis=0):
        return _wrap(np.stack([np.asarray(_cells(a)) for a in arrays], axis=axis).astype(object))

    @staticmethod
    def concat(arrays, axis=0):
        return _wrap(np.concatenate([np.asarray(_cells(a)) for a in arrays], axis=axis).astype(object))

    @staticmethod
    def reshape(x, shape):
        return _wrap(np.reshape(_cells(x), shape)) if _traced(x) else np.reshape(x, shape)

    @staticmethod
    def sum(x, axis=None):
        if not _traced(x) or _empty(x, axis):
            return np.sum(np.zeros(x.shape) if _traced(x) else x, axis=axis)
        return _wrap(_ADD.reduce(x.cells, axis=axis))

    @staticmethod
    def count_nonzero(x, axis=None):
        if not _traced(x) or _empty(x, axis):
            return np.count_nonzero(np.zeros(x.shape) if _traced(x) else x, axis=axis)
        return _wrap(_ADD.reduce(_NONZERO(x.cells), axis=axis))

    @staticmethod
    def searchsorted(a, v, side="left"):
        if not _traced(a, v):
            return np.searchsorted(a, v, side=side)
        if _traced(a) or np.ndim(a) != 1:
            raise TraceError("searchsorted in a traced or many-dimensional array")
        return _apply(_searchsorted(np.asarray(a, dtype=float).tolist(), side), v)

    @staticmethod
    def take(x, indices, axis=None):
        """``x``'s entries at ``indices`` along ``axis`` (flattened for None), as NumPy's take."""
        if not _traced(x, indices):
            return np.take(x, indices, axis=axis)
        cells = np.asarray(_cells(x)).ravel() if axis is None else np.asarray(_cells(x))
        axis = 0 if axis is None else axis % cells.ndim
        along = np.moveaxis(cells, axis, -1)
        index = np.asarray(_cells(indices))
        out = np.empty(along.shape[:-1] + index.shape, dtype=object)
        for position in np.ndindex(along.shape[:-1]):
            for at in np.ndindex(index.shape):
                out[position + at] = _pick(index[at], along[position])
        return _wrap(np.moveaxis(out, tuple(range(along.ndim - 1, out.ndim)),
                                 tuple(range(axis, axis + index.ndim))))

    @staticmethod
    def take_along_axis(x, indices, axis):
        if not _traced(x, indices):
            return np.take_along_axis(x, indices, axis=axis)
        cells, index = np.asarray(_cells(x)), np.asarray(_cells(indices))
        along, index = np.moveaxis(cells, axis, -1), np.moveaxis(index, axis, -1)
        shape = np.broadcast_shapes(along.shape[:-1], index.shape[:-1])
        along = np.broadcast_to(along, shape + along.shape[-1:])
        index = np.broadcast_to(index, shape + index.shape[-1:])
        out = np.empty(index.shape, dtype=object)
        for position in np.ndindex(index.shape):
            out[position] = _pick(index[position], along[position[:-1]])
        return _wrap(np.moveaxis(out, -1, axis))

    @staticmethod
    def argmax(x, axis=None):
        if not _traced(x):
            return np.argmax(x, axis=axis)
        cells = x.cells.ravel() if axis is None else np.moveaxis(x.cells, axis, -1)
        out = np.empty(cells.shape[:-1], dtype=object)
        for position in np.ndindex(out.shape):
            out[position] = _argmax(cells[position])
        return _wrap(out)

    @staticmethod
    def clip(x, low, high):
        if not _traced(x, low, high):
            return np.clip(x, low, high)
        return _apply(_MINIMUM, _apply(_MAXIMUM, x, low), high)


def _elementwise(ufunc, fold):
    """A namespace function: ``ufunc`` recorded where an operand is traced, else NumPy's ``fold``."""
    return staticmethod(lambda *operands: _apply(ufunc, *operands) if _traced(*operands) else fold(*operands))


for _name, _ufunc, _fold in (
        ("where", _WHERE, np.where), ("maximum", _MAXIMUM, np.maximum), ("minimum", _MINIMUM, np.minimum),
        ("abs", _ABS, np.abs), ("atan2", _ATAN2, np.atan2), ("hypot", _HYPOT, np.hypot),
        ("copysign", _COPYSIGN, np.copysign), ("isfinite", _ISFINITE, np.isfinite),
        ("isnan", _ISNAN, np.isnan),
        *((name, ufunc, getattr(np, {"asin": "arcsin", "acos": "arccos", "atan": "arctan"}.get(name, name)))
          for name, ufunc in _UNARY.items())):
    setattr(_Namespace, _name, _elementwise(_ufunc, _fold))

#: The namespace of :class:`SymArray` (:func:`sailsim.physics.frames.namespace` finds it on the arrays).
NAMESPACE = _Namespace()


# ------------------------------------------------------------------------------------------ trees


def _leaves(tree, values: list, key: list) -> None:
    """Append ``tree``'s numbers to ``values`` (arrays flattened) and its structure to ``key``: tuples
    (named ones too), lists and dicts of arrays, numbers, None and strings."""
    kind = type(tree)
    if kind is float or kind is np.float64:  # scipy's times are NumPy's floats
        values.append(float(tree))
        key.append("f")
    elif kind is np.ndarray:
        if tree.dtype.kind not in "fbi":  # unsigned integers wrap around, Python's do not
            raise TraceError(f"an array of dtype {tree.dtype}")
        values.extend(tree.ravel().tolist())
        key.append((tree.shape, tree.dtype.kind))
    elif tree is None or kind is str:
        key.append(tree)
    elif kind is int or kind is bool or isinstance(tree, np.generic):
        if isinstance(tree, np.unsignedinteger):
            raise TraceError("unsigned integers wrap around, Python's do not")
        values.append(tree.item() if isinstance(tree, np.generic) else tree)
        key.append(_kind(tree))
    elif isinstance(tree, (tuple, list)):
        key.append((kind, len(tree)))
        for item in tree:
            _leaves(item, values, key)
    elif kind is dict:
        key.append((dict, tuple(tree)))
        for item in tree.values():
            _leaves(item, values, key)
    else:
        raise TraceError(f"a leaf of type {kind.__name__}")


def _arguments(args: tuple, values: list, key: list) -> None:
    """:func:`_leaves` of each of ``args`` in turn, the floats, float arrays and None of a loop's calls
    taken without a call each (the derivative's ``t, y`` and flows are most of the calls of a run)."""
    for arg in args:
        kind = type(arg)
        if kind is np.ndarray and arg.dtype.kind == "f":
            values += arg.ravel().tolist()
            key.append((arg.shape, "f"))
        elif kind is float:
            values.append(arg)
            key.append("f")
        elif arg is None:
            key.append(None)
        else:
            _leaves(arg, values, key)


def _inputs(shape: tuple, letter: str, names: list) -> SymArray:
    """A :class:`SymArray` of ``shape`` whose cells are new inputs of kind ``letter`` ("f", "i" or "b"),
    their names appended to ``names`` in C order."""
    cells = np.empty(shape, dtype=object)
    for index in np.ndindex(shape):
        names.append(f"a{len(names)}")
        cells[index] = _Var(names[-1], letter)
    return SymArray(cells)


def _symbolic(tree, names: list):
    """``tree`` with its arrays and numbers replaced by recorded inputs (their names appended to
    ``names``): an array by a :class:`SymArray` of its shape, a number by a 0-d one."""
    kind = type(tree)
    if kind is np.ndarray or kind in (float, int, bool) or isinstance(tree, np.generic):
        array = np.asarray(tree)
        letter = "b" if array.dtype.kind == "b" else "i" if array.dtype.kind in "iu" else "f"
        return _inputs(array.shape, letter, names)
    if isinstance(tree, tuple):
        items = [_symbolic(item, names) for item in tree]
        return kind(*items) if hasattr(tree, "_fields") else tuple(items)
    if isinstance(tree, list):
        return [_symbolic(item, names) for item in tree]
    if kind is dict:
        return {name: _symbolic(item, names) for name, item in tree.items()}
    return tree


def _array_code(tree) -> str | None:
    """The source of an output array of cells as a NumPy array (bool where all are bools, int64 where all
    are integers or bools), None for another part of an output."""
    if type(tree) is not SymArray:
        return None
    cells = tree.cells
    kinds = {_kind(c) for c in cells.flat}
    dtype = "_bool" if kinds <= {"b"} else "_int" if kinds <= {"b", "i"} else "_float"

    def nested(a):
        return "[" + "".join(f"{nested(x)}, " for x in a) + "]" if isinstance(a, np.ndarray) and a.ndim \
            else _code(a)

    shape = "" if cells.ndim else ".reshape(())"
    return f"_array({nested(cells) if cells.ndim else _code(cells.item())}, {dtype}){shape}"


def _result(tree, constants: dict, leaf=_array_code) -> str:
    """The source of an expression that builds the output ``tree`` from the recorded values: each part
    that ``leaf`` writes (by default the arrays of cells, :func:`_array_code`) as it does, tuples, named
    tuples, lists and dicts rebuilt, other leaves constants of the function (named in ``constants``,
    copied at each call)."""
    code = leaf(tree)
    if code is not None:
        return code
    if isinstance(tree, tuple):
        items = ", ".join(_result(item, constants, leaf) for item in tree)
        if hasattr(tree, "_fields"):
            name = f"_k{len(constants)}"
            constants[name] = type(tree)
            return f"{name}({items})"
        return f"({items},)"
    if isinstance(tree, list):
        return "[" + ", ".join(_result(item, constants, leaf) for item in tree) + "]"
    if type(tree) is dict:
        return "{" + ", ".join(f"{k!r}: {_result(v, constants, leaf)}" for k, v in tree.items()) + "}"
    name = f"_k{len(constants)}"
    constants[name] = copy.deepcopy(tree)
    return f"_copy({name})"


def _source(names: list, result: str) -> str:
    """The straight-line function of the inputs ``names`` (in one list) returning ``result``, the operations
    that feed no output left out."""
    needed = _names(result)
    lines = []
    for name, expression, reads in reversed(_TAPE):
        if name in needed:
            lines.append(f"    {name} = {expression}")
            needed.update(reads)
    unpack = f"    {', '.join(names)}, = inputs\n" if names else ""
    return f"def straight(inputs):\n{unpack}" + "\n".join(reversed(lines)) + f"\n    return {result}\n"


def _names(source: str) -> set:
    """The recorded values' names (``v`` and a number) that ``source`` reads."""
    return set(re.findall(r"\bv[0-9]+\b", source))


def straight(function, *args):
    """``function`` (pure, of trees of arrays and numbers) traced at ``args`` and compiled: a function of
    the list of the numbers of such arguments (in :func:`_leaves`' order) that returns the result.  Raises
    :class:`TraceError` (or the error of an operation the symbolic arrays do not support) where it
    cannot trace."""
    names: list = []
    symbolic = [_symbolic(a, names) for a in args]
    constants: dict = {}
    with _RECORDING:
        _reset()
        try:
            with np.errstate(all="ignore"):  # NumPy's warnings on the constants
                source = _source(names, _result(function(*symbolic), constants))
            constants.update(_TABLES)
        finally:
            _reset()
    namespace = {**_GLOBALS, **constants, "_array": np.array, "_float": float, "_bool": bool,
                 "_int": np.int64, "_copy": copy.copy}
    exec(compile(source, "<sailsim straight-line loop>", "exec"), namespace)  # noqa: S102 - our own code
    return namespace["straight"]


_NOT_YET = object()


class _Compiled:
    """A pure function compiled once per structure of its arguments (:func:`straight`); None where it
    cannot be (then or at a call whose numbers leave Python's float arithmetic).  Its first argument (the
    loop's hold with its split flows' numbers, the same object for all the calls of a segment:
    :meth:`StraightLoop._first`) is flattened once per object."""

    _MEMOS = ("cache", "first")  # (sailsim.sim.programs)

    def __init__(self, function):
        self.function, self.cache = function, {}
        self.first = (_NOT_YET, [], ())  # the last first argument, its numbers and structure

    def __call__(self, first, *args):
        memo = self.first  # read once: another thread may replace it (one tuple, replaced whole)
        if first is not memo[0]:
            flat, structure = [], []
            try:
                _leaves(first, flat, structure)
            except TraceError:
                return None
            self.first = memo = (first, flat, tuple(structure))
        values, key = memo[1] + [], [memo[2]]
        try:
            _arguments(args, values, key)
        except TraceError:
            return None
        key = tuple(key)
        function = self.cache.get(key)
        if function is None:
            try:
                function = straight(self.function, first, *args)
            except Exception:  # untraceable code: the generic code runs it (and raises its own errors)
                function = False
            self.cache[key] = function
        if function is False:
            return None
        try:
            return function(values)
        except (ArithmeticError, ValueError):  # NumPy would give an infinity or a NaN here
            return None


def compiled(function):
    """``function`` (pure, of trees of arrays and numbers) through straight-line code where it traces and the
    numbers stay within float arithmetic, else itself: the same results (to an ulp of the elementary
    functions).  Its first argument is flattened once per object (the same for most calls)."""
    fast = _Compiled(function)

    def call(*args):
        out = fast(*args)
        return function(*args) if out is None else out

    return call


_SHARED: OrderedDict = OrderedDict()  # derivatives' code by what they read: key -> (its objects, the code)
_SHARING = threading.Lock()

#: The most derivatives' codes kept by :func:`shared` (the least recently used go first; some 30 kB each
#: with the objects they keep): one per environment of a Gymnasium ``SyncVectorEnv`` of that many.
MOST_SHARED = 256


def shared(loop, code, flows_traced: bool, *parts, constants=()):
    """The code of the derivative of an earlier loop that computes what ``loop``'s does (the same model,
    boat, environment and actuators by identity, the time-varying wind and current too where they are
    traced with it, the same force and constant wind and current, the same ``parts``, such as a count of
    boats; a discrete controller, which the derivative does not read, or the same continuous one, whose
    owner keeps what the derivative reads of it, and sensors or none alike: it then reads the held
    measurement or the state; the same ``constants`` objects, such as the parts of split flows that the
    code holds), else ``code``, kept for the loops to come: a learning environment builds a loop for every
    action, with the same boat."""
    flows = (loop.wind, loop.current)
    objects = (loop.model, loop.boat, loop.environment, loop.actuators,
               *(v for v in flows if flows_traced and callable(v)), *((loop.controller,) if loop.continuous
                                                                    else ()), *constants)
    constant = tuple(None if callable(v) else (v.shape, v.tobytes()) for v in flows)
    measured = loop.continuous and loop.sensors is not None
    key = (*map(id, objects), loop.exact, loop.fixed, measured, constant, *parts)  # constant flows by value
    with _SHARING:
        entry = _SHARED.get(key)
        if entry is not None and all(a is b for a, b in zip(entry[0], objects)):
            _SHARED.move_to_end(key)
            return entry[1]
        _SHARED[key] = (objects, code)
        if len(_SHARED) > MOST_SHARED:
            _SHARED.popitem(last=False)
        return code


_OWN_FLOWS = (None, None)  # the flow arguments that leave the loop's own wind and current to the traced code


class _Numbers(NamedTuple):
    """The numbers of a flow that splits itself (its ``split()``), given to the code in its first argument
    (:meth:`StraightLoop._first`): the code rebuilds the flow from them (``joined``) with its constants, and
    evaluates it at each stage."""

    numbers: tuple


def _split(flow):
    """``(constants, numbers)`` of a flow of a family that splits itself, as a learning environment's wind
    of each period (:class:`sailsim.envs.wind.EpisodeWind`: its ``split()`` and ``joined(constants,
    numbers)``); None for another flow."""
    split = getattr(flow, "split", None)
    return split() if callable(split) and callable(getattr(type(flow), "joined", None)) else None


class StraightLoop:
    """The derivative and the rows of one boat's :class:`sailsim.sim.core.Loop` (N = 1) through straight-line
    code (:func:`straight`), the loop's own methods where that cannot run: the same numbers, the same
    errors (a non-finite command raises the loop's :class:`sailsim.io.InputError`).

    A wind or current that varies in time is traced with the loop (a series' interpolation and a tide's
    sine are straight-line code too, a quarter of the cost of the generic code's at every call), unless
    ``trace_flows`` is False (a loop built for one step, as a learning environment's: loops of other flow
    objects then share their code, a flow that splits itself into constants and numbers traced with its
    numbers as inputs, others evaluated before each call); one that does not trace (a user's function with
    Python control flow) is evaluated before each call instead and given to the code as its argument.

    The derivative's code is shared with earlier loops alike (:func:`shared`) where the controller is
    discrete, or continuous and ``kept``: the same object for every loop, what the derivative reads of it
    unchanged (a learning environment's own heading controller, whose reference only its samples read)."""

    def __init__(self, loop, trace_flows: bool = True, kept: bool = False):
        self.loop = loop
        self.traced = traced = copy.copy(loop)
        traced.check = False  # commands checked on the numbers, below
        own = (loop.wind, loop.current)
        self.flows_traced = trace_flows or not any(map(callable, own))  # with the loop (until that fails)
        splits = (None, None) if self.flows_traced else tuple(map(_split, own))
        self.numbers = tuple(None if s is None else _Numbers(s[1]) for s in splits)  # their flow arguments
        self.flows = FlowsAt(loop, skip=tuple(s is not None for s in splits))
        self._held = (_NOT_YET, None)  # the last hold and the first argument of its calls

        def traced_call(method):
            """``method`` of the traced loop, as a function of ``(first, t, y, wind, current)``: ``first``
            the hold and, for the wind and the current, the numbers of a flow of the loop's family
            (:func:`_split`) or None (:meth:`_first`); a wind or current given is its value at ``t``, None
            the loop's own (traced at ``t``, or rebuilt from its numbers)."""

            def call(first, t, y, wind, current):
                hold, *numbers = first
                traced.wind, traced.current = (
                    type(mine).joined(_split(mine)[0], n.numbers) if n is not None
                    else mine if given is None else given
                    for given, mine, n in zip((wind, current), own, numbers))
                return method(t, y, hold)

            return call

        self._rates, self._row, self._sample = (_Compiled(traced_call(m)) for m in
                                                (traced.rates, traced.row, traced.sample))
        if kept or not loop.continuous:  # loops alike share the derivative's code
            held = [x for flow, s in zip(own, splits) if s is not None for x in (type(flow), s[0])]
            self._rates = shared(loop, self._rates, self.flows_traced, constants=held)

    def _first(self, hold):
        """The codes' first argument: ``hold`` and the split flows' numbers, one tuple per hold (a code
        flattens its first argument once per object)."""
        memo = self._held
        if memo[0] is not hold:
            memo = self._held = (hold, (hold, *self.numbers))
        return memo[1]

    def _velocities(self, t):
        """The flow arguments at ``t`` (s): None for a flow constant in time, traced with the loop or split
        (its numbers in :meth:`_first`), else its value (as the kernels take it)."""
        if self.flows_traced or not any(self.flows.varies):
            return _OWN_FLOWS
        return self.flows(t)

    def _flows_outside(self) -> bool:
        """After a call that gave None: True (once) where a trace failed while the time-varying flows were
        traced with the loop or split, which then takes their values as arguments."""
        split = any(n is not None for n in self.numbers)
        if not (split or self.flows_traced and any(self.flows.varies)):
            return False
        codes = (code for fast in (self._rates, self._row, self._sample) for code in fast.cache.values())
        if any(code is False for code in codes):
            self.flows_traced, self.numbers, self.flows = False, (None, None), FlowsAt(self.loop)
            self._held = (_NOT_YET, None)
            return True
        return False

    def _check(self, delta_s, delta_r, t) -> None:
        """The loop's error if the sail or rudder command ``(1,)`` (rad) at ``t`` (s) is not finite."""
        if self.loop.check and not (math.isfinite(delta_s[0]) and math.isfinite(delta_r[0])):
            check_command(Command(delta_s, delta_r), self.loop.controller, t)

    def derivative(self, t, y, hold):
        """``y_dot`` ``(1, m)`` at ``t`` (s), as :meth:`sailsim.sim.core.Loop.derivative`."""
        out = self._rates(self._first(hold), t, y, *self._velocities(t))
        if out is None:
            return self.derivative(t, y, hold) if self._flows_outside() else self.loop.derivative(t, y, hold)
        y_dot, command = out
        self._check(*command, t)
        return y_dot

    def row(self, t, y, hold):
        """A trajectory row at ``t`` (s), as :meth:`sailsim.sim.core.Loop.row`."""
        out = self._row(self._first(hold), t, y, *self._velocities(t))
        if out is None:
            return self.row(t, y, hold) if self._flows_outside() else self.loop.row(t, y, hold)
        if self.loop.continuous and not self.loop.servo:
            self._check(out[1][:, 0], out[1][:, 1], t)
        return out

    def sample(self, t, y, hold):
        """``(y, hold)`` after the controller's sample at ``t`` (s), as
        :meth:`sailsim.sim.core.Loop.sample`."""
        out = self._sample(self._first(hold), t, y, *self._velocities(t))
        if out is None:
            return self.sample(t, y, hold) if self._flows_outside() else self.loop.sample(t, y, hold)
        if not self.loop.continuous:
            self._check(*out[1].command, t)
        return out

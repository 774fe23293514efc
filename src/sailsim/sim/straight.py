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

import copy
import math

import numpy as np

from ..control.interface import Command, check_command
from .core import flow_at

__all__ = ["TraceError", "SymArray", "straight", "StraightLoop"]


class TraceError(TypeError):
    """A value was asked to decide Python control flow, or an operation has no straight-line form."""


class _Var:
    """One recorded value: its name in the generated code and its kind ("f" float, "i" integer, "b" bool)."""

    __slots__ = ("name", "kind")

    def __init__(self, name: str, kind: str):
        self.name, self.kind = name, kind


_TAPE: list = []  # the operations being recorded: (name, expression, names it reads)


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


def _emit(kind: str, template: str, *operands) -> _Var:
    name = f"v{len(_TAPE)}"
    _TAPE.append((name, template.format(*map(_code, operands)),
                  [o.name for o in operands if type(o) is _Var]))
    return _Var(name, kind)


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
    if type(b) is not _Var and float(b) == 2.0 and type(a) is _Var:
        return _emit(a.kind, "{0} * {0}", a)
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


_ADD = _element("{0} + {1}", np.add)
_SUB = _element("{0} - {1}", np.subtract)
_MUL = _element("{0} * {1}", np.multiply)
_DIV = _element("{0} / {1}", np.true_divide, "f")
_MOD = _element("{0} % {1}", np.remainder)
_POW = np.frompyfunc(_power, 2, 1)
_NEG = _element("-{0}", np.negative)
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
    kind = "b" if _kind(a) == _kind(b) == "b" else "f"
    return _emit(kind, "{1} if {0} else {2}", condition, a, b)


_WHERE = np.frompyfunc(_where_element, 3, 1)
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
_NONZERO = _element("1 if {0} else 0", lambda a: int(bool(a)), "i")

#: What the generated code calls: Python's floats and the C library's functions.
_GLOBALS = {"inf": math.inf, "nan": math.nan, "_pow": math.pow, "_atan2": math.atan2, "_hypot": math.hypot,
            "_copysign": math.copysign, "_isfinite": math.isfinite, "_isnan": math.isnan,
            **{f"_{name}": getattr(math, name) for name in _UNARY}}


def _cells(x):
    """The object array (or number, or numeric array) an operand stands for."""
    if type(x) is SymArray:
        return x.cells
    if isinstance(x, (np.ndarray, int, float, bool, np.generic)):
        return x
    raise TraceError(f"no straight-line form for an operand of type {type(x).__name__}")


def _wrap(result):
    return SymArray(result if isinstance(result, np.ndarray) else np.array(result, dtype=object))


def _apply(ufunc, *operands) -> SymArray:
    return _wrap(ufunc(*map(_cells, operands)))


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

    __add__ = lambda self, other: _apply(_ADD, self, other)  # noqa: E731
    __radd__ = lambda self, other: _apply(_ADD, other, self)  # noqa: E731
    __sub__ = lambda self, other: _apply(_SUB, self, other)  # noqa: E731
    __rsub__ = lambda self, other: _apply(_SUB, other, self)  # noqa: E731
    __mul__ = lambda self, other: _apply(_MUL, self, other)  # noqa: E731
    __rmul__ = lambda self, other: _apply(_MUL, other, self)  # noqa: E731
    __truediv__ = lambda self, other: _apply(_DIV, self, other)  # noqa: E731
    __rtruediv__ = lambda self, other: _apply(_DIV, other, self)  # noqa: E731
    __mod__ = lambda self, other: _apply(_MOD, self, other)  # noqa: E731
    __rmod__ = lambda self, other: _apply(_MOD, other, self)  # noqa: E731
    __pow__ = lambda self, other: _apply(_POW, self, other)  # noqa: E731
    __rpow__ = lambda self, other: _apply(_POW, other, self)  # noqa: E731
    __and__ = __rand__ = lambda self, other: _apply(_AND, self, other)  # noqa: E731
    __or__ = __ror__ = lambda self, other: _apply(_OR, self, other)  # noqa: E731
    __xor__ = __rxor__ = lambda self, other: _apply(_XOR, self, other)  # noqa: E731
    __neg__ = lambda self: _apply(_NEG, self)  # noqa: E731
    __pos__ = lambda self: self  # noqa: E731
    __abs__ = lambda self: _apply(_ABS, self)  # noqa: E731
    __invert__ = lambda self: _apply(_INVERT, self)  # noqa: E731
    __lt__ = lambda self, other: _apply(_COMPARE["lt"], self, other)  # noqa: E731
    __le__ = lambda self, other: _apply(_COMPARE["le"], self, other)  # noqa: E731
    __gt__ = lambda self, other: _apply(_COMPARE["gt"], self, other)  # noqa: E731
    __ge__ = lambda self, other: _apply(_COMPARE["ge"], self, other)  # noqa: E731
    __eq__ = lambda self, other: _apply(_COMPARE["eq"], self, other)  # noqa: E731
    __ne__ = lambda self, other: _apply(_COMPARE["ne"], self, other)  # noqa: E731
    __hash__ = object.__hash__


def _traced(*arrays) -> bool:
    return any(type(a) is SymArray for a in arrays)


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
        if not _traced(x):
            return np.sum(x, axis=axis)
        return _wrap(_ADD.reduce(x.cells, axis=axis))

    @staticmethod
    def count_nonzero(x, axis=None):
        if not _traced(x):
            return np.count_nonzero(x, axis=axis)
        return _wrap(_ADD.reduce(_NONZERO(x.cells), axis=axis))

    @staticmethod
    def where(condition, a, b):
        return _apply(_WHERE, condition, a, b) if _traced(condition, a, b) else np.where(condition, a, b)

    @staticmethod
    def maximum(a, b):
        return _apply(_MAXIMUM, a, b) if _traced(a, b) else np.maximum(a, b)

    @staticmethod
    def minimum(a, b):
        return _apply(_MINIMUM, a, b) if _traced(a, b) else np.minimum(a, b)

    @staticmethod
    def clip(x, low, high):
        if not _traced(x, low, high):
            return np.clip(x, low, high)
        return _apply(_MINIMUM, _apply(_MAXIMUM, x, low), high)

    @staticmethod
    def abs(x):
        return _apply(_ABS, x) if _traced(x) else np.abs(x)

    @staticmethod
    def atan2(y, x):
        return _apply(_ATAN2, y, x) if _traced(y, x) else np.atan2(y, x)

    @staticmethod
    def hypot(a, b):
        return _apply(_HYPOT, a, b) if _traced(a, b) else np.hypot(a, b)

    @staticmethod
    def copysign(a, b):
        return _apply(_COPYSIGN, a, b) if _traced(a, b) else np.copysign(a, b)

    @staticmethod
    def isfinite(x):
        return _apply(_ISFINITE, x) if _traced(x) else np.isfinite(x)

    @staticmethod
    def isnan(x):
        return _apply(_ISNAN, x) if _traced(x) else np.isnan(x)


def _unary(name: str):
    ufunc, fold = _UNARY[name], getattr(np, {"asin": "arcsin", "acos": "arccos", "atan": "arctan"}.get(name, name))
    return staticmethod(lambda x: _apply(ufunc, x) if _traced(x) else fold(x))


for _name in _UNARY:
    setattr(_Namespace, _name, _unary(_name))

#: The namespace of :class:`SymArray` (:func:`sailsim.physics.frames.namespace` finds it on the arrays).
NAMESPACE = _Namespace()


# ------------------------------------------------------------------------------------------ trees


def _leaves(tree, values: list, key: list) -> None:
    """Append ``tree``'s numbers to ``values`` (arrays flattened) and its structure to ``key``: tuples
    (named ones too), lists and dicts of arrays, numbers, None and strings."""
    kind = type(tree)
    if kind is np.ndarray:
        if tree.dtype.kind not in "fbiu":
            raise TraceError(f"an array of dtype {tree.dtype}")
        values.extend(tree.ravel().tolist())
        key.append((tree.shape, tree.dtype.kind))
    elif kind is float or kind is int or kind is bool or isinstance(tree, np.generic):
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
    elif tree is None or kind is str:
        key.append(tree)
    else:
        raise TraceError(f"a leaf of type {kind.__name__}")


def _symbolic(tree, names: list):
    """``tree`` with its arrays and numbers replaced by recorded inputs (their names appended to
    ``names``): an array by a :class:`SymArray` of its shape, a number by a 0-d one."""
    kind = type(tree)
    if kind is np.ndarray or kind in (float, int, bool) or isinstance(tree, np.generic):
        array = np.asarray(tree)
        letter = "b" if array.dtype.kind == "b" else "i" if array.dtype.kind in "iu" else "f"
        cells = np.empty(array.shape, dtype=object)
        for index in np.ndindex(array.shape):
            names.append(f"a{len(names)}")
            cells[index] = _Var(names[-1], letter)
        return SymArray(cells)
    if isinstance(tree, tuple):
        items = [_symbolic(item, names) for item in tree]
        return kind(*items) if hasattr(tree, "_fields") else tuple(items)
    if isinstance(tree, list):
        return [_symbolic(item, names) for item in tree]
    if kind is dict:
        return {name: _symbolic(item, names) for name, item in tree.items()}
    return tree


def _template(tree, outputs: list):
    """The output ``tree`` as a template for :func:`_rebuild`: each array a ``(slice, shape, dtype)`` of the
    flat outputs (their cells appended to ``outputs``), constants kept."""
    if type(tree) is SymArray:
        cells = tree.cells
        start = len(outputs)
        outputs.extend(cells.ravel().tolist())
        dtype = bool if all(_kind(c) == "b" for c in outputs[start:]) else float
        return ("array", slice(start, len(outputs)), cells.shape, dtype)
    if isinstance(tree, tuple):
        items = tuple(_template(item, outputs) for item in tree)
        return ("tuple", type(tree), items)
    if isinstance(tree, list):
        return ("list", list, tuple(_template(item, outputs) for item in tree))
    if type(tree) is dict:
        return ("dict", tuple(tree), tuple(_template(item, outputs) for item in tree.values()))
    return ("constant", copy.deepcopy(tree))


def _rebuild(template, flat):
    tag = template[0]
    if tag == "array":
        _, part, shape, dtype = template
        return np.array(flat[part], dtype=dtype).reshape(shape)
    if tag == "tuple":
        _, kind, items = template
        built = [_rebuild(item, flat) for item in items]
        return kind(*built) if hasattr(kind, "_fields") else kind(built)
    if tag == "list":
        return [_rebuild(item, flat) for item in template[2]]
    if tag == "dict":
        return dict(zip(template[1], (_rebuild(item, flat) for item in template[2])))
    return copy.copy(template[1])


def _source(names: list, outputs: list) -> str:
    """The straight-line function of the inputs ``names`` returning ``outputs``, the operations that feed
    no output left out."""
    needed = {o.name for o in outputs if type(o) is _Var}
    lines = []
    for name, expression, reads in reversed(_TAPE):
        if name in needed:
            lines.append(f"    {name} = {expression}")
            needed.update(reads)
    body = "\n".join(reversed(lines))
    returned = ", ".join(_code(o) for o in outputs)
    return f"def straight({', '.join(names)}):\n{body}\n    return ({returned},)\n"


def straight(function, *args):
    """``function`` (pure, of trees of arrays and numbers) traced at ``args`` and compiled: a function of
    the flat numbers of such arguments (:func:`_leaves`' order) returning the flat numbers of its result,
    and the template that rebuilds the result from them (:func:`_rebuild`).  Raises :class:`TraceError`
    (or the error of an operation that the symbolic arrays do not support) where it cannot trace."""
    names: list = []
    symbolic = [_symbolic(a, names) for a in args]
    del _TAPE[:]
    try:
        result = function(*symbolic)
        outputs: list = []
        template = _template(result, outputs)
        source = _source(names, outputs)
    finally:
        del _TAPE[:]
    namespace = dict(_GLOBALS)
    exec(compile(source, "<sailsim straight-line loop>", "exec"), namespace)  # noqa: S102 - our own code
    return namespace["straight"], template


class _Compiled:
    """A pure function compiled once per structure of its arguments (:func:`straight`); None where it
    cannot be (then or at a call whose numbers leave Python's float arithmetic)."""

    def __init__(self, function):
        self.function, self.cache = function, {}

    def __call__(self, *args):
        values, key = [], []
        try:
            _leaves(args, values, key)
        except TraceError:
            return None
        key = tuple(key)
        entry = self.cache.get(key)
        if entry is None:
            try:
                entry = straight(self.function, *args)
            except Exception:  # untraceable code: the generic code runs it (and raises its own errors)
                entry = False
            self.cache[key] = entry
        if entry is False:
            return None
        function, template = entry
        try:
            return _rebuild(template, function(*values))
        except (ArithmeticError, ValueError):  # NumPy would give an infinity or a NaN here
            return None


class StraightLoop:
    """The derivative and the rows of one boat's :class:`sailsim.sim.core.Loop` (N = 1) through straight-line
    code (:func:`straight`), the loop's own methods where that cannot run: the same numbers, the same
    errors (a non-finite command raises the loop's :class:`sailsim.io.InputError`)."""

    def __init__(self, loop):
        self.loop = loop
        self.traced = traced = copy.copy(loop)
        traced.check = False  # commands checked on the numbers, below
        self.flows = [callable(v) for v in (loop.wind, loop.current)]

        def rates(t, y, hold, wind, current):
            traced.wind, traced.current = (w if f else v for w, f, v in
                                           zip((wind, current), self.flows, (loop.wind, loop.current)))
            return traced.rates(t, y, hold)

        def row(t, y, hold, wind, current):
            traced.wind, traced.current = (w if f else v for w, f, v in
                                           zip((wind, current), self.flows, (loop.wind, loop.current)))
            return traced.row(t, y, hold)

        self._rates, self._row = _Compiled(rates), _Compiled(row)

    def _velocities(self, t):
        """The wind and current at ``t`` where they vary in time (as the kernels take them), else None."""
        return [flow_at(v, t) if f else None for v, f in zip((self.loop.wind, self.loop.current), self.flows)]

    def _check(self, command, t) -> None:
        if self.loop.check and not all(math.isfinite(a) for a in (*command[0].ravel(), *command[1].ravel())):
            check_command(Command(*command), self.loop.controller, t)

    def derivative(self, t, y, hold):
        """``y_dot`` ``(1, m)`` at ``t`` (s), as :meth:`sailsim.sim.core.Loop.derivative`."""
        out = self._rates(t, y, hold, *self._velocities(t))
        if out is None:
            return self.loop.derivative(t, y, hold)
        y_dot, command = out
        self._check(command, t)
        return y_dot

    def row(self, t, y, hold):
        """A trajectory row at ``t`` (s), as :meth:`sailsim.sim.core.Loop.row`."""
        out = self._row(t, y, hold, *self._velocities(t))
        if out is None:
            return self.loop.row(t, y, hold)
        if self.loop.continuous and not self.loop.servo:
            self._check((out[1][:, 0], out[1][:, 1]), t)
        return out

"""Straight-line code of N boats' derivative, samples and summands: the trace of :mod:`sailsim.sim.straight`
written out as NumPy operations on the boats' ``(N,)`` columns.

For a batch of a few thousand boats, the generic kernels' Python (the :class:`sailsim.physics.frames.Vector`
algebra, the namespace and memo look-ups, the tests of structural zeros) costs about as much as their
arithmetic.  The derivative of the loop is traced once on symbolic arrays of one boat, as
:func:`sailsim.sim.straight.straight` traces one boat's loop: the state, the held command (of a sampled
controller; a continuous one's hold and numbers, as its flow is read at every stage), the time, the wind
and current, and every per-boat number of the boat, the environment and the actuators (an array whose
first axis is the batch's) are its inputs, every shared number a constant.  Each recorded operation is
then written as the same NumPy operation on the N boats' columns (``np.where`` for a choice, NumPy's own
functions), so the code computes what the generic code computes, operation by operation, with the
operations that feed no output left out; an operation of a ufunc writes its value into the memory of an
operand that nothing reads after it, or into its output's row (``out=``: the same numbers, fewer arrays
made), and the sines and cosines of the state that a sample computes serve the derivative and the
summands at the same state.

The first evaluation is checked against the generic code, number for number: where they differ (an array
taken for a per-boat one that is not, such as a shared ``(3,)`` triple in a batch of three boats) or where
the loop does not trace, the generic code runs.  A continuous controller's flow is part of the derivative:
its hold (state, measurement) is then an input of the derivative too.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import functools
import math
import re

import numpy as np

from ..control.interface import check_command
from . import straight as _straight
from .core import FlowsAt, Hold, flow_at
from .straight import SymArray, TraceError, _code, _inputs, _kind

__all__ = ["ColumnsLoop", "columns_code"]

#: The NumPy forms of the templates whose Python forms do not act on arrays element by element.
_NUMPY_FORMS = {
    "{1} if {0} else {2}": "_where({0}, {1}, {2})",
    "not {0}": "_not({0})",
    "{0} > {1} or ({0} != {0} and {1} == {1})": "_better({0}, {1})",
    "{0} if {0} > {1} or {0} != {0} else {1}": "_maximum({0}, {1})",
    "{0} if {0} < {1} or {0} != {0} else {1}": "_minimum({0}, {1})",
    "float({0})": "_cast({0}, _float)",
    "bool({0})": "_cast({0}, _bool)",
    "int({0})": "_cast({0}, _int)",
    "1 if {0} else 0": "_cast({0} != 0, _int)",
}


def _cast(value, dtype):
    return np.asarray(value).astype(dtype)


def _column(count: int, dtype, cell) -> np.ndarray:
    """The ``(count,)`` array of ``cell`` (``(count,)`` or a number): one that the code computed (an array of
    its own, not an input's view) as it is."""
    if type(cell) is np.ndarray and cell.shape == (count,) and cell.dtype == dtype and cell.flags.owndata:
        return cell
    out = np.empty(count, dtype=dtype)
    out[...] = cell
    return out


def _place(out: np.ndarray, shape: tuple, fills) -> np.ndarray:
    """``out`` ``(k, count)``, one row per cell of an output in C order of ``shape``, with the rows that the
    code did not compute in place written (``fills``: ``(row, cell)``, a cell ``(count,)`` or a number),
    as the ``(count, *shape)`` array, each column contiguous, as :func:`sailsim.physics.frames.stack`
    lays out the models' rates."""
    for row, cell in fills:
        out[row] = cell
    return out.T.reshape((out.shape[1], *shape))


def _scalar(value, dtype) -> np.ndarray:
    """A 0-d output: a value that turned out per boat is not one (the generic code runs)."""
    value = np.asarray(value, dtype=dtype)
    if value.ndim:
        raise ValueError("a per-boat value where the traced boat gave a scalar")
    return value.reshape(())


#: What the generated code calls: NumPy's functions.
_GLOBALS = {
    "inf": math.inf, "nan": math.nan, "_pow": np.power, "_atan2": np.arctan2, "_hypot": np.hypot,
    "_copysign": np.copysign, "_isfinite": np.isfinite, "_isnan": np.isnan, "_sqrt": np.sqrt,
    "_sin": np.sin, "_cos": np.cos, "_tan": np.tan, "_asin": np.arcsin, "_acos": np.arccos,
    "_atan": np.arctan, "_exp": np.exp, "_log": np.log, "_tanh": np.tanh, "_where": np.where,
    "_not": np.logical_not, "_maximum": np.maximum, "_minimum": np.minimum,
    "_better": lambda a, b: (a > b) | ((a != a) & (b == b)),
    "_bisect_left": lambda table, v: np.searchsorted(table, v, side="left"),
    "_bisect_right": lambda table, v: np.searchsorted(table, v, side="right"),
    "_cast": _cast, "_column": _column, "_place": _place, "_empty": np.empty, "_scalar": _scalar,
    "_float": np.float64, "_bool": np.bool_, "_int": np.int64, "_copy": copy.copy, "_add": np.add,
    "_subtract": np.subtract, "_multiply": np.multiply, "_divide": np.true_divide, "_negative": np.negative,
    "_absolute": np.absolute,
}

#: The ufuncs (names in :data:`_GLOBALS`) that the generated code's operators and functions call: a value
#: computed by one of them can be written into the memory of an operand that is not read again.
_UFUNCS = {ast.Add: "_add", ast.Sub: "_subtract", ast.Mult: "_multiply", ast.Div: "_divide",
           ast.USub: "_negative", "abs": "_absolute",
           **{name: name for name in ("_pow", "_atan2", "_hypot", "_copysign", "_sqrt", "_sin", "_cos",
                                      "_tan", "_asin", "_acos", "_atan", "_exp", "_log", "_tanh",
                                      "_maximum", "_minimum")}}


_VALUES = re.compile(r"\b[av][0-9]+\b")  # a recorded value or an input in the generated code
_PLACE = re.compile(r"\b_p([0-9]+)\b")  # the same in a form of an expression (_ufunc_form)


def _ufunc_call(expression: str) -> tuple | None:
    """``(ufunc, operands)`` of an expression of the generated code that one of :data:`_UFUNCS` computes
    (its operands' sources), else None: parsed once per form of the expression, its values' names aside."""
    names = _VALUES.findall(expression)
    position = iter(range(len(names)))
    call = _ufunc_form(_VALUES.sub(lambda _: f"_p{next(position)}", expression))
    if call is None:
        return None
    return call[0], [_PLACE.sub(lambda m: names[int(m.group(1))], o) for o in call[1]]


@functools.lru_cache(maxsize=4096)
def _ufunc_form(expression: str) -> tuple | None:
    """:func:`_ufunc_call` of an expression whose values are named ``_p0``, ``_p1``, ..."""
    node = ast.parse(expression, mode="eval").body
    if isinstance(node, ast.BinOp):
        ufunc, operands = _UFUNCS.get(type(node.op)), [node.left, node.right]
    elif isinstance(node, ast.UnaryOp):
        ufunc, operands = _UFUNCS.get(type(node.op)), [node.operand]
    elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
        ufunc, operands = _UFUNCS.get(node.func.id), node.args
    else:
        return None
    return None if ufunc is None else (ufunc, tuple(ast.unparse(o) for o in operands))


def _into(call: tuple, out: str) -> str:
    """The source of ``call`` (:func:`_ufunc_call`) writing its value into the array ``out``."""
    ufunc, operands = call
    out = f"out={out}" if ufunc in ("_maximum", "_minimum") else out  # NumPy: these by keyword only
    return f"{ufunc}({', '.join(operands)}, {out})"


def _letter(array: np.ndarray) -> str:
    """The kind of a recorded input of ``array``'s cells: "f", "i" or "b"."""
    if array.dtype.kind not in "fbi":  # unsigned integers wrap around differently
        raise TraceError(f"an array of dtype {array.dtype}")
    return {"b": "b", "i": "i"}.get(array.dtype.kind, "f")


def _batched(tree, count: int, names: list, columns: list, every: bool, seen: dict | None = None):
    """``tree`` with each array whose first axis has ``count`` entries replaced by a symbolic array of one
    boat (its columns appended to ``columns``, its cells' names to ``names``), and, with ``every``, each
    other number or array too (whole, a cell each); the rest (and dataclasses' other fields) as it is.
    Without ``every``, sailsim's objects (a controller, its reference) are walked attribute by attribute
    too, each once (``seen``: id -> its replacement, so that an object met twice is one)."""
    if every:  # arguments: each leaf its own inputs, in _flat's order (an array met twice is two)
        return _walked(tree, count, names, columns, every, {})
    if seen is None:
        seen = {}
    if id(tree) in seen:
        return seen[id(tree)][1]
    out = _walked(tree, count, names, columns, every, seen)
    seen[id(tree)] = (tree, out)  # the tree held: its id is not reused while the walk goes on
    return out


def _walked(tree, count: int, names: list, columns: list, every: bool, seen: dict):
    kind = type(tree)
    if kind is np.ndarray and tree.ndim and tree.shape[0] == count:
        symbolic = _inputs((1, *tree.shape[1:]), _letter(tree), names)
        columns.extend(tree[(slice(None), *index)] for index in np.ndindex(tree.shape[1:]))
        return symbolic
    if every and (kind is np.ndarray or kind in (float, int, bool) or isinstance(tree, np.generic)):
        array = np.asarray(tree)
        symbolic = _inputs(array.shape, _letter(array), names)
        columns.extend(array[index] for index in np.ndindex(array.shape))
        return symbolic
    if dataclasses.is_dataclass(tree) and not isinstance(tree, type):
        changes = {}
        for f in dataclasses.fields(tree):
            value = getattr(tree, f.name)
            new = _batched(value, count, names, columns, every, seen)
            if new is not value:
                changes[f.name] = new
        return dataclasses.replace(tree, **changes) if changes else tree
    if isinstance(tree, (tuple, list)):
        items = [_batched(item, count, names, columns, every, seen) for item in tree]
        if all(a is b for a, b in zip(items, tree)):
            return tree
        if kind is list:
            return items
        return kind(*items) if hasattr(tree, "_fields") else tuple(items)
    if kind is dict:
        return {key: _batched(value, count, names, columns, every, seen) for key, value in tree.items()}
    if not every and hasattr(tree, "__dict__") and kind.__module__.startswith("sailsim."):
        changes = {key: _batched(value, count, names, columns, every, seen)
                   for key, value in vars(tree).items()}
        changes = {key: value for key, value in changes.items() if value is not getattr(tree, key)}
        if not changes:
            return tree
        new = copy.copy(tree)
        for key, value in changes.items():
            setattr(new, key, value)
        return new
    return tree


def _flat(tree, count: int, columns: list, key: list) -> None:
    """The columns of ``tree`` in the order of :func:`_batched` with ``every`` (appended to ``columns``: views
    of the arrays, numbers as NumPy's) and its structure (to ``key``)."""
    kind = type(tree)
    if kind is np.ndarray:
        shape = tree.shape
        if shape and shape[0] == count:
            key.append(("column", shape[1:], tree.dtype))
            if len(shape) == 1:
                columns.append(tree[:])
            elif len(shape) == 2:
                columns.extend([tree[:, j] for j in range(shape[1])])
            else:
                columns.extend(tree[(slice(None), *index)] for index in np.ndindex(shape[1:]))
        else:
            key.append(("cells", shape, tree.dtype))
            columns.extend(tree[index] for index in np.ndindex(shape))
    elif kind is float or kind is int or kind is bool or isinstance(tree, np.generic):
        value = np.asarray(tree)
        key.append(("cells", (), value.dtype))
        columns.append(value[()])
    elif kind is tuple or kind is list or isinstance(tree, tuple):
        key.append((kind, len(tree)))
        for item in tree:
            _flat(item, count, columns, key)
    elif kind is dict:
        key.append((dict, tuple(tree)))
        for item in tree.values():
            _flat(item, count, columns, key)
    elif tree is None or kind is str:
        key.append(tree)
    else:
        raise TraceError(f"a leaf of type {kind.__name__}")


def _columns_code(given: dict, direct: set, rows: dict, buffers: list):
    """The writer of an output's arrays for the N boats (:func:`sailsim.sim.straight._result`'s ``leaf``):
    an array given as an argument as the argument itself (``_given[i]``, ``given`` mapping the symbolic
    arguments' ids to their positions); another array of one boat (traced, or a constant one whose first
    axis is the boat's) as the ``(N, ...)`` array of its cells' columns, the rows of a buffer (``_o`` and
    its number, its shape appended to ``buffers``) into which the operations of the values of ``direct``
    write (each once: ``rows`` gets its buffer and row), a 0-d one as a 0-d array; None for another
    part."""

    def code(tree) -> str | None:
        if id(tree) in given:
            return f"_given[{given[id(tree)]}]"
        if type(tree) is np.ndarray and tree.ndim and tree.shape[0] == 1 and tree.dtype.kind in "fbi":
            cells = tree  # a constant array of the traced boat's: the same for every boat
        elif type(tree) is SymArray:
            cells = tree.cells
        else:
            return None
        kinds = {_kind(c) for c in cells.flat} or {"f"}  # an empty array: float64, as the kernels make it
        dtype = "_bool" if kinds <= {"b"} else "_int" if kinds <= {"b", "i"} else "_float"
        if not cells.ndim:
            return f"_scalar({_code(cells.item())}, {dtype})"
        if cells.shape[0] != 1:
            raise TraceError("an output whose first axis is not the boats'")
        if cells.ndim == 1:
            return f"_column(_count, {dtype}, {_code(cells.item())})"
        buffer = f"_o{len(buffers)}"
        buffers.append((buffer, cells.size, dtype))
        fills = []
        for row, cell in enumerate(cells.flat):
            name = _code(cell)
            if dtype == "_float" and name in direct and name not in rows:
                rows[name] = f"{buffer}[{row}]"
            else:
                fills.append(f"({row}, {name}), ")
        return f"_place({buffer}, {cells.shape[1:]!r}, ({''.join(fills)}))"

    return code


#: The most operations of a trace: more (an array of the N boats read as a constant, so traced for each
#: boat) and the generic code runs.
_MAX_OPERATIONS = 20_000


def _programs(names: list, slow: int, tree, constants: dict, given: dict, arrays: set, shared: bool) -> str:
    """The source of two functions of the recorded tape: ``prelude(inputs)``, the values that read only the
    first ``slow`` inputs (the loop's constants and the held command), and ``body(inputs, hoisted,
    _count, _given)``, which returns the output ``tree`` (:func:`_columns_code`; ``constants``: its
    constants, ``given``: the ids of the arguments, ``_given``) from those and the other inputs.  Each
    value is deleted after its last use (its memory reused while it is in the cache); a float array of
    the N boats (one that reads an input of ``arrays``, the N boats' arrays, given where every float
    input is a float64) is computed into the memory of its output's row, or of an operand of its own
    that nothing reads after it, where a ufunc computes it (the same numbers, fewer arrays made); with
    ``shared``, the sine and the cosine of such an input are ``_shared(ufunc, input)`` (:class:`_Shared`),
    never written over; the operations that feed no output are left out."""
    tape = _straight._TAPE
    kinds = {value.name: value.kind for value in _straight._SEEN.values()}
    fast = set(names[slow:])
    columns = set(arrays)
    for name, _, reads in tape:
        if any(r in fast for r in reads):
            fast.add(name)
        if any(r in columns for r in reads):
            columns.add(name)
    calls = {name: _ufunc_call(expression) for name, expression, _ in tape
             if name in columns and kinds[name] == "f"}
    trigonometry = {name: call for name, call in calls.items() if shared and call and name in fast
                    and call[0] in ("_sin", "_cos") and call[1][0] in arrays}
    rows: dict = {}
    buffers: list = []
    result = _straight._result(tree, constants, _columns_code(
        given, {name for name, call in calls.items() if call and name in fast and name not in trigonometry},
        rows, buffers))
    outputs = set(_VALUES.findall(result)) | set(rows)
    trigonometry = {name: call for name, call in trigonometry.items() if name not in outputs}
    columns.difference_update(trigonometry)

    def lines(needed: set, wanted, keep: set) -> list:
        out = []
        for name, expression, reads in reversed(tape):
            if name in needed and wanted(name):
                last = sorted({r for r in reads if r not in needed and r[0] == "v" and r not in keep})
                free = [r for r in last if r in columns and kinds[r] == "f" and (r in fast) == (name in fast)]
                if name in trigonometry:
                    expression = f"_shared({trigonometry[name][0]}, {trigonometry[name][1][0]})"
                elif calls.get(name) and (name in rows or free):  # the body's own values, not the hoisted
                    expression = _into(calls[name], rows.get(name) or free[0])
                if last:
                    out.append(f"    del {', '.join(last)}")
                out.append(f"    {name} = {expression}")
                needed.update(reads)
        return out[::-1]

    needed = outputs
    body = lines(needed, lambda name: name in fast, set())
    hoisted = sorted((n for n in needed if n[0] == "v" and n not in fast), key=lambda n: int(n[1:]))
    prelude = lines(set(hoisted), lambda name: True, set(hoisted))
    unpack = f"    {', '.join(names)}, = inputs\n" if names else ""
    take = f"    {', '.join(hoisted)}, = hoisted\n" if hoisted else ""
    made = "".join(f"    {b} = _empty(({size}, _count), {dtype})\n" for b, size, dtype in buffers)
    return (f"def prelude(inputs):\n{unpack}" + "".join(line + "\n" for line in prelude)
            + f"    return ({''.join(h + ', ' for h in hoisted)})\n\n\n"
            + f"def body(inputs, hoisted, _count, _given):\n{unpack}{take}{made}"
            + "".join(line + "\n" for line in body)
            + f"    return {result}\n")


def columns_code(function, names: list, slow: int, *symbolic, arrays=frozenset(), shared=None):
    """``function`` traced at the symbolic arguments ``symbolic`` (their inputs ``names``, of which the first
    ``slow`` change seldom) and written for N boats: ``(prelude, body)`` of :func:`_programs`, ``inputs``
    the columns and numbers of ``names`` in order (``arrays``: those that are arrays of the N boats, where
    every float input is a float64; ``shared``: a method of a :class:`_Shared`, or None)."""
    constants: dict = {}
    with _straight._RECORDING:
        _straight._reset()
        _straight._FORMS.update(_NUMPY_FORMS)
        _straight._LIMIT[0] = _MAX_OPERATIONS
        try:
            with np.errstate(all="ignore"):  # NumPy's warnings on the constants
                given = {id(a): i for i, a in enumerate(symbolic) if type(a) is SymArray}
                source = _programs(names, slow, function(*symbolic), constants, given, arrays,
                                   shared is not None)
            constants.update((name, np.asarray(table)) for name, table in _straight._TABLES.items())
        finally:
            _straight._reset()
            _straight._FORMS.clear()
            _straight._LIMIT[0] = _straight.MOST_OPERATIONS
    namespace = {**_GLOBALS, **constants, "_shared": shared}
    exec(compile(source, "<sailsim straight-line columns>", "exec"), namespace)  # noqa: S102 - our own code
    return namespace["prelude"], namespace["body"]


def _same(a, b) -> bool:
    """Whether two output trees hold the same numbers (NaN equal to NaN) in the same structure."""
    if isinstance(a, tuple) or isinstance(b, tuple):
        return (type(a) is type(b) and len(a) == len(b)) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) or isinstance(b, dict):
        return type(a) is type(b) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if a is None or b is None or isinstance(a, str):
        return a == b
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)


class _Columns:
    """``method(loop, *arguments)`` of the N-boat loop ``loop`` through straight-line NumPy code (module
    docstring): ``parts``, the names of the loop's attributes whose per-boat arrays are inputs (the rest of
    them constants); the first ``held`` arguments change seldom (they are flattened, and the values that
    read only them and the loop's constants computed, once per object; ``shared``: :func:`columns_code`'s;
    ``flows``: the loop's :class:`sailsim.sim.core.FlowsAt`).  Calling it gives the method's value, or None
    where the generic code must run."""

    def __init__(self, loop, count: int, method, parts: tuple[str, ...], held: int, shared, flows: FlowsAt):
        self.loop, self.count, self.method, self.parts, self.held = loop, count, method, parts, held
        self.shared = shared  # a method of a _Shared: the sines and cosines of the inputs
        self.functions: dict = {}  # structure of a call's arguments -> its code (False: the generic one)
        self.last = (None, None, ())  # the last held arguments, the code and the values it hoisted
        self.held_flat = ((), [], [])  # held arguments kept with their columns and structure
        self.flows = flows  # the time-varying wind and current at t (shared by the loop's three codes)
        self.constant_flows = not any(self.flows.varies)

    def _compile(self, arguments, flows):
        """``(prelude, body, fixed)``: the code at ``arguments`` (ending with the wind and the current, None
        for the loop's own constant ones), with the loop's per-boat constants as its first inputs
        (``fixed``, their columns)."""
        loop, count = self.loop, self.count
        traced = copy.copy(loop)
        traced.check = False
        names: list = []
        fixed: list = []
        seen: dict = {}
        for part in self.parts:
            setattr(traced, part, _batched(getattr(loop, part), count, names, fixed, False, seen))
        own = [None if given is not None else _batched(flow_at(velocity, 0.0), count, names, fixed, False)
               for given, velocity in zip(flows, (loop.wind, loop.current))]
        given: list = []
        symbolic = list(_batched(tuple(arguments[:self.held]), count, names, given, True))
        slow = len(names)
        symbolic += _batched(tuple(arguments[self.held:]), count, names, given, True)
        cells = fixed + given  # NumPy's arrays and numbers
        arrays = ({name for name, c in zip(names, cells) if type(c) is np.ndarray and c.shape == (count,)}
                  if all(c.dtype == np.float64 for c in cells if c.dtype.kind == "f") else set())

        def call(*arguments):
            traced.wind, traced.current = (
                (lambda _t, v=(given if mine is None else mine): v)
                for given, mine in zip(arguments[-2:], own))
            return self.method(traced, *arguments[:-2])

        return (*columns_code(call, names, slow, *symbolic, arrays=arrays, shared=self.shared), fixed)

    def _held_columns(self, held: tuple):
        """The columns and structure (:func:`_flat`) of the held arguments, kept while the same objects come
        back: the columns are views of their arrays, so a change in place is seen.  Not kept where a part
        is a list or a dict (its items may be replaced) or a cell (a number copied out of an array)."""
        kept_held, columns, key = self.held_flat
        if len(kept_held) != len(held) or any(a is not b for a, b in zip(held, kept_held)):
            columns, key = [], []
            for item in held:
                _flat(item, self.count, columns, key)
            if all(type(part) is not tuple or part[0] not in (list, dict, "cells") for part in key):
                self.held_flat = (held, columns, key)
        return columns, key

    def _run(self, entry, arguments, columns):
        prelude, body, fixed = entry
        held = arguments[:self.held]
        inputs = fixed + columns
        last, code, hoisted = self.last
        if (code is not prelude or len(held) != len(last) or any(a is not b for a, b in zip(held, last))
                or _writeable(held)):
            hoisted = prelude(inputs)
            self.last = (held, prelude, hoisted)
        return body(inputs, hoisted, self.count, arguments)

    def __call__(self, t, *arguments):
        """The method's value at ``arguments`` (``t`` the time, s, for the wind and current), else None."""
        loop = self.loop
        flows = (None, None) if self.constant_flows else self.flows(t)
        arguments = (*arguments, *flows)
        try:
            held_columns, held_key = self._held_columns(arguments[:self.held])
            columns, key = held_columns + [], [(tuple, len(arguments)), *held_key]
            for argument in arguments[self.held:]:
                _flat(argument, self.count, columns, key)
        except TraceError:
            return None
        key = tuple(key)
        entry = self.functions.get(key)
        if entry is None:
            generic = self.method(loop, *arguments[:-2])
            try:
                entry = self._compile(arguments, flows)
                same = _same(self._run(entry, arguments, columns), generic)
            except Exception:  # untraceable code: the generic code runs it (and raises its own errors)
                same = False
            self.functions[key] = entry if same else False
            return generic
        if entry is False:
            return None
        try:
            return self._run(entry, arguments, columns)
        except ValueError:  # a value per boat where the traced boat had one for all
            return None


class _Shared:
    """The sines and cosines of input arrays of the N boats that the code of a loop's samples computed
    last (:meth:`keep`), for the code of its derivative and summands (:meth:`recall`): each value where
    the argument holds the same bits (against a copy: the same numbers), else computed."""

    def __init__(self):
        self.kept: dict = {}  # ufunc -> (the argument's base array, a copy of the argument, the value)

    def keep(self, ufunc, x: np.ndarray) -> np.ndarray:
        value = ufunc(x)
        if x.dtype == np.float64:
            self.kept[ufunc] = (x.base, x.copy(), value)
        return value

    def recall(self, ufunc, x: np.ndarray) -> np.ndarray:
        kept = self.kept.get(ufunc)
        if (kept is not None and kept[0] is x.base and kept[1].shape == x.shape and x.dtype == np.float64
                and (kept[1].view(np.int64) == x.view(np.int64)).all()):
            return kept[2]
        return ufunc(x)


def _writeable(tree) -> bool:
    """Whether ``tree`` holds an array that may change in place (its hoisted values then computed again)."""
    if isinstance(tree, tuple):
        return any(_writeable(x) for x in tree)
    return type(tree) is np.ndarray and tree.flags.writeable


class ColumnsLoop:
    """The derivative, the samples and the summands of the means of the N-boat loop ``loop`` (a
    :class:`sailsim.sim.batch._Engine`, N >= 2) through straight-line NumPy code (module docstring), the
    loop's own methods where that cannot run: the same numbers.  What reads only the held command (a
    sampled controller's) or the hold (a continuous one's, whose flow the derivative reads at every stage)
    and the loop's constants is computed once per hold; the sines and cosines of the state that a sample
    computes, again by the derivative and the summands at the same state (the first stage of the step
    from the sample's time, the step end of the sample).

    ``share``: the derivative's code is that of an earlier loop of the same count of boats that computes
    what this one's does (:func:`sailsim.sim.straight.shared`: with a continuous controller, the same
    object, of which the caller keeps what the derivative reads): a learning environment builds a loop for
    every action of its N boats."""

    def __init__(self, loop, count: int, share: bool = False):
        self.loop = loop
        plant = ("boat", "environment", "actuators")
        every = (*plant, "controller", "sensors")
        trigonometry, flows = _Shared(), FlowsAt(loop)  # a sample's or summands' time is a stage's too
        if loop.continuous:  # the controller's numbers, the sensors' presence (not their numbers, seeds)
            self._rates = _Columns(loop, count, lambda traced, hold, t, y: traced.rates(t, y, hold),
                                   (*plant, "controller"), 1, trigonometry.recall, flows)
        else:
            self._rates = _Columns(loop, count, lambda traced, command, t, y: traced.rates(
                t, y, Hold(None, None, command))[0], plant, 1, trigonometry.recall, flows)
        if share:
            self._rates.functions = _straight.shared(loop, self._rates.functions, False, count)
        self._sample = _Columns(loop, count, type(loop).sample, every, 0, trigonometry.keep, flows)
        self._summands = _Columns(loop, count, type(loop).summands, every, 0, trigonometry.recall, flows)

    def derivative(self, t, y, hold):
        """``y_dot`` ``(N, m)`` at ``t`` (s), as :meth:`sailsim.sim.core.Loop.derivative` (a continuous
        controller's command checked as the loop checks it)."""
        loop = self.loop
        if not loop.continuous:
            out = self._rates(t, hold.command, t, y)
            return loop.derivative(t, y, hold) if out is None else out
        out = self._rates(t, hold, t, y)
        if out is None:
            return loop.derivative(t, y, hold)
        y_dot, command = out
        if loop.check and not (np.isfinite(command.delta_s).all() and np.isfinite(command.delta_r).all()):
            check_command(command, loop.controller, t)
        return y_dot

    def summands(self, t, y, hold):
        """The values of the loop's ``mean_columns`` at a step end ``t`` (s), as
        :meth:`sailsim.sim.batch._Engine.summands`."""
        out = self._summands(t, t, y, hold)
        return self.loop.summands(t, y, hold) if out is None else out

    def sample(self, t, y, hold):
        """``(y, hold)`` after the controller's sample at ``t`` (s), as
        :meth:`sailsim.sim.core.Loop.sample`."""
        out = self._sample(t, t, y, hold)
        if out is None:
            return self.loop.sample(t, y, hold)
        for angle in out[1].command:  # arrays of this code's, read-only as the loop's clip makes them
            angle.flags.writeable = False
        return out

"""The batched engine compiled with JAX: :func:`simulate_batch_jax` (``pip install 'sailsim[jax]'``).

Same arguments, same :class:`~sailsim.sim.batch.BatchResult`, same kernels and engine pieces as
:func:`sailsim.sim.batch.simulate_batch`: the model's ``rhs`` runs under ``jax.numpy`` (the kernels
take their namespace from their arrays), the steps in ``lax.scan``, the whole run in one ``jax.jit``,
compiled once per configuration and shapes (the parameters are its arguments, see
:func:`simulate_batch_jax`; the traced program is kept between processes, :mod:`sailsim.sim.programs`).
JAX is imported on the first call, which also switches JAX to float64 (``jax_enable_x64``): the numbers
are the NumPy engine's to rounding.

A controller must then be traceable: written with the array namespace of its observation (``t`` is a
traced scalar, the observation's fields JAX arrays), its state a pytree of arrays.  A non-finite command
is caught at the sample instants and raises the same :class:`sailsim.io.InputError` as the NumPy engine,
after the run.  The run goes on the default JAX
device (a GPU where one is installed).  Wind and current given as functions of ``t`` must be
traceable too: :class:`sailsim.environment.WindSeries` and :class:`sailsim.environment.SinusoidalCurrent`
are (named tuples, their arrays become arguments of the compiled run); another function is a constant
of the compiled code.

How a long run is compiled on a CPU (:func:`_vectorised`, from ``VECTORISE_FROM`` boat-steps, or with
``vectorise=True``): the run's jaxpr is evaluated once more, its float64 ``sin`` and ``cos`` in fdlibm's
polynomials (XLA on a CPU leaves them to libm, one number at a time) and a state stacked from its columns
kept as those columns (XLA would fuse the models' last operations into one loop over the stacked array,
which it does not vectorise), each sine and cosine (float32's too) computed once and stored (XLA would
copy its polynomial into every loop that reads it), that of a column plus a scalar from the column's.  On
a CPU a step then takes a half to a third of the time (``benchmarks/jax_batched.py``); the numbers move by
the sin's and cos's rounding only.  (``atan2`` stays XLA's: its own polynomial, vectorised; fdlibm's in
its place made the continuous Fig. 4 batch a quarter slower.)

Two options of this engine only (:func:`simulate_batch_jax`): ``dtype = "float32"``, and the boats split
across the default backend's devices when it has several.  JAX sees a CPU as one device unless told more
(``JAX_NUM_CPU_DEVICES=k`` in the environment, read when JAX starts); XLA shares one device's operations
among the cores, each operation waiting for all of them, while a device per core runs its boats through on
its own, which is what counts on a loaded machine.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import numpy as np

from ..control.allocation import plain_fields
from ..params import Boat
from .batch import STAGES_SCOPE, BatchResult, _Engine, simulate_batch, stack_rows
from .programs import Program, cache_directory

__all__ = ["simulate_batch_jax"]


def _jax():
    try:
        import jax
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError("the JAX backend needs JAX: pip install 'sailsim[jax]'") from error
    jax.config.update("jax_enable_x64", True)
    enable_cache(jax)
    return jax


def enable_cache(jax) -> None:
    """JAX's persistent compilation cache in ``$SAILSIM_CACHE`` or ``~/.cache/sailsim/jax`` (unless JAX was
    given a cache directory already): a compiled run is compiled once per machine, not once per process.
    Programs that compile in 0.1 s or more are kept (JAX's default, 1 s, would compile the functional
    environment's seven small functions again in each process: about 1 s of its first reset and step,
    against 0.2 s to read them back)."""
    if jax.config.jax_compilation_cache_dir:
        return
    jax.config.update("jax_compilation_cache_dir", cache_directory())
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.1)


#: The engine's attributes that are data (traced arguments of the compiled run); the others are static.
_DATA = ("boat", "environment", "wind", "current", "controller", "actuators", "sensors")


def _split(obj, leaves: list, foils: bool = True):
    """The skeleton of ``obj`` (hashable), its numbers and arrays appended to ``leaves``.

    Floats and arrays are leaves, a tuple of numbers one array leaf; other tuples, dataclasses and
    objects with attributes (a controller) are walked; anything else (Python ints such as counts and
    sample ratios, bools, strings, None, functions) is static, kept in the skeleton as is; so are a
    boat's stall or table foils of plain numbers and its limits where ``foils`` (:func:`_static_parts`).
    """
    if isinstance(obj, (float, np.floating)) or hasattr(obj, "__array_namespace__"):
        leaves.append(obj)  # a number, a NumPy or JAX array
        return None
    if isinstance(obj, tuple) and obj and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                              for x in obj):
        leaves.append(np.asarray(obj, dtype=float))
        return None
    if isinstance(obj, tuple):
        return type(obj), tuple(_split(x, leaves, foils) for x in obj)
    if dataclasses.is_dataclass(obj) or (hasattr(obj, "__dict__") and not callable(obj)):
        kept = _static_parts(obj) if foils else ()
        return type(obj), tuple((name, ("static", value) if name in kept else _split(value, leaves, foils))
                                for name, value in vars(obj).items())
    return "static", obj


def _static_parts(boat) -> tuple[str, ...]:
    """The parts of ``boat`` (if it is a :class:`~sailsim.params.Boat`) that :func:`_split` keeps static:
    its stall and table foils of plain numbers (one for all boats) and its limits (numbers too), so that
    the sail's trim and the rudder's lift inverse are looked up in tables of those numbers
    (:mod:`sailsim.control.allocation`: some 700 operations a step, where a traced foil's search records
    some 20,000).  Another foil or travel compiles again."""
    if not isinstance(boat, Boat) or not plain_fields(boat.limits):
        return ()
    foils = tuple(name for name in ("sail", "rudder", "keel")
                  if getattr(boat, name).model != "paper" and plain_fields(getattr(boat, name)))
    return (*foils, "limits") if foils else ()


def _build(skeleton, leaves):
    """``obj`` back from :func:`_split`'s skeleton, with the values of the iterator ``leaves``."""
    if skeleton is None:
        return next(leaves)
    kind, parts = skeleton
    if kind == "static":
        return parts
    if issubclass(kind, tuple):
        items = [_build(p, leaves) for p in parts]
        return kind(*items) if hasattr(kind, "_fields") else kind(items)
    obj = object.__new__(kind)  # frozen dataclasses too: their fields are set as stored, not re-checked
    obj.__dict__.update((name, _build(p, leaves)) for name, p in parts)
    return obj


@functools.lru_cache(maxsize=16)
def _compiled(static: tuple, skeleton, vectorise: bool):
    """The jitted run for an engine's static attributes and data skeleton (cached: equal shapes compile
    once).  The state is carried from step to step as its columns; ``vectorise``: the run compiled through
    :func:`_vectorised`."""
    jax = _jax()
    jnp, lax = jax.numpy, jax.lax

    def run(leaves, state0):
        engine = object.__new__(_Engine)
        engine.__dict__.update(static)
        engine.__dict__.update(zip(_DATA, _build(skeleton, iter(leaves))))
        n_steps, every, every_sensor, n_mean, dt = (engine.n_steps, engine.every, engine.every_sensor,
                                                    engine.n_mean, engine.dt)
        record_every = engine.record_every or n_steps

        def step(carry, k):
            columns, hold, failed, t_failed, sums, bad_time = carry
            y = jnp.stack(columns, axis=1)
            t = k * dt
            y, failed, t_failed = engine.advance(y, hold, failed, t_failed, t)
            live = k < n_steps
            if every_sensor:
                hold = lax.cond(live & (k % every_sensor == 0),
                                lambda: engine.measure(t, y, hold, k // every_sensor), lambda: hold)
            if every:
                y, hold = lax.cond(live & (k % every == 0), lambda: engine.sample(t, y, hold),
                                   lambda: (y, hold))
                bad_time = lax.cond(live & (k % every == 0),
                                    lambda: engine.flag_commands(bad_time, t, y, hold),
                                    lambda: bad_time)
            if n_mean:
                sums = lax.cond(k > n_steps - n_mean,
                                lambda: tuple(s + v for s, v in zip(sums, engine.summands(t, y, hold))),
                                lambda: sums)
            return (_columns(y), hold, failed, t_failed, sums, bad_time), None

        def chunk(carry, ks):
            carry, _ = lax.scan(step, carry, ks)
            return carry, engine.row(ks[-1] * dt, jnp.stack(carry[0], axis=1), carry[1])

        y, hold = engine.begin(state0)
        count = engine.count
        carry = (_columns(y), hold, jnp.zeros(count, dtype=bool), jnp.full(count, math.nan),
                 tuple(jnp.zeros(count) for _ in engine.mean_columns),
                 engine.flag_commands(jnp.full((count, 2), math.nan), 0.0, y, hold))
        first = engine.row(0.0, y, hold)
        n_chunks = n_steps // record_every
        steps = jnp.arange(1, n_steps + 1)
        carry, rows = lax.scan(chunk, carry, steps[:n_chunks * record_every].reshape(n_chunks, record_every))
        carry, _ = lax.scan(step, carry, steps[n_chunks * record_every:])
        columns, hold, failed, t_failed, sums, bad_time = carry
        history = jax.tree_util.tree_map(lambda a, b: jnp.concat([a[None], b]), first, rows)
        return (history, engine.row(n_steps * dt, jnp.stack(columns, axis=1), hold), sums, failed, t_failed,
                bad_time)

    return Program(jax.jit(_vectorised(jax, run) if vectorise else run),
                   (__name__, static, skeleton, vectorise))


def _columns(y) -> tuple:
    """The columns ``(N,)`` of ``y`` ``(N, m)``."""
    return tuple(y[:, j] for j in range(y.shape[1]))


# ------------------------------------------------------------------------ what XLA compiles better
# XLA on a CPU calls libm for each float64 sin and cos (one number at a time), and fuses the models' last
# operations into the concatenation that stacks a state's columns (N, m), a loop over its N m elements
# that it does not vectorise either; three quarters of a step went there.  _vectorised evaluates the
# run's jaxpr again with (1) fdlibm's sin and cos in float64 arithmetic, which XLA vectorises, and (2) an
# (N, m) array stacked from columns kept as those columns, as long as what uses it works column by column
# (slices, squeezes, elementwise operations, broadcasts of a column, reductions over the columns); where
# the whole array is needed it is stacked then; and (3) each sine and cosine stored (_stored): XLA's fusion
# copies cheap operations into each fused loop that reads them, a sine's 40 into four or five loops, which
# had made two fifths of a continuous Fig. 4 step; (4) the sine and cosine of a column shifted by a
# scalar (the heading error psi - psi_r, psi_r the same for every boat) from those of the column and the
# scalar's, sin(a + s) = sin a cos s + cos a sin s; (5) the Runge-Kutta stages' loop (one traced stage,
# sailsim.sim.batch._chained_stages) unrolled: a stage's last operations fuse with the next's again (a
# sampled Fig. 4 step at N = 10,000 a tenth faster).  Same operations on the same numbers otherwise: the
# results move by the sin's and cos's rounding only (within 1 ulp of libm's; (4): a few units of 2^-53,
# no more than the rounding of a + s itself moves them).

# FreeBSD msun, from Sun's fdlibm (1993): e_rem_pio2.c reduces x by n pi/2 with pi/2 in three 33-bit parts
# and their tails (Cody and Waite), exact while |n| < 2^20; k_sin.c and k_cos.c are minimax polynomials
# on [-pi/4, pi/4] of the reduced argument y0 + y1.  Beyond |x| = 2^20 pi/2 (1.6e6 rad) the reduction
# is no longer exact: the error grows as |x| 2^-53 (3e-8 at 1e8 rad), where libm's stays within 1 ulp.
_INVPIO2 = 6.36619772367581382433e-01
_PIO2 = ((1.57079632673412561417e00, 6.07710050650619224932e-11),
         (6.07710050630396597660e-11, 2.02226624879595063154e-21),
         (2.02226624871116645580e-21, 8.47842766036889956997e-32))
_SIN = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
        2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_COS = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
        -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def sincos(jnp, x):
    """``(sin x, cos x)`` of a float64 array ``x`` (rad), fdlibm's (above), within 1 ulp of libm's."""
    n = jnp.round(x * _INVPIO2)
    r = x - n * _PIO2[0][0]  # exact: n has at most 21 bits and the part 33
    w = n * _PIO2[0][1]
    for head, tail in _PIO2[1:]:
        t = r
        w = n * head
        r = t - w
        w = n * tail - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w  # x - n pi/2 = y0 + y1, to about 118 bits
    z = y0 * y0
    s1, s2, s3, s4, s5, s6 = _SIN
    v = z * y0
    sin = y0 - ((z * (0.5 * y1 - v * (s2 + z * (s3 + z * (s4 + z * (s5 + z * s6))))) - y1) - v * s1)
    c1, c2, c3, c4, c5, c6 = _COS
    z2 = z * z
    half = 0.5 * z
    w = 1.0 - half
    cos = w + (((1.0 - w) - half) + (z * (z * (c1 + z * (c2 + z * c3)) + z2 * z2 * (c4 + z * (c5 + z * c6)))
                                     - y0 * y1))
    quadrant = n.astype(jnp.int32) & 3
    odd, negative = (quadrant & 1) == 1, (quadrant & 2) == 2  # sin(y + pi/2) = cos y, sin(y + pi) = -sin y
    sine, cosine = jnp.where(odd, cos, sin), jnp.where(odd, sin, cos)
    return jnp.where(negative, -sine, sine), jnp.where(negative != odd, -cosine, cosine)


def _stored(jnp, value):
    """``value``, bit for bit, divided by a one XLA cannot fold (``value == value``: 1, or 0 for a NaN, which
    stays a NaN): XLA's fusion does not copy a division into the loops that read it (an expensive
    operation) but computes it once, with what it is made of, and stores it."""
    return value / jnp.equal(value, value).astype(value.dtype)


#: The most columns kept as columns: a state's or a row's (6 to 12), not a foil table's hundreds of rows
#: (JAX's searchsorted lays them beside its queries), whose every operation would become hundreds.
_WIDEST = 16


class _Stacked:
    """An ``(N, m)`` array stacked from its ``m`` columns ``(N,)``, kept as them (:func:`_vectorised`)."""

    def __init__(self, columns):
        self.columns = list(columns)
        self.shape = (self.columns[0].shape[0], len(self.columns))
        self.ndim = 2

    def array(self, jnp):
        return jnp.stack(self.columns, axis=1)


def _vectorised(jax, function):
    """``function`` evaluated from its jaxpr again, sin and cos and stacked columns as the comment above says
    (the jaxprs of ``scan``, ``cond`` and ``while`` rewritten the same way, calls of jitted functions
    inlined)."""
    jnp = jax.numpy
    try:
        from jax.extend.core import ClosedJaxpr, Literal
    except ImportError:  # pragma: no cover - JAX < 0.4.32
        from jax.core import ClosedJaxpr, Literal
    elementwise = {"add", "sub", "mul", "div", "neg", "abs", "sign", "max", "min", "pow", "integer_pow",
                   "sqrt", "rsqrt", "exp", "log", "tanh", "atan2", "sin", "cos", "tan", "asin", "acos",
                   "atan", "floor", "ceil", "round", "rem", "select_n", "is_finite", "convert_element_type",
                   "and", "or", "not", "xor", "eq", "ne", "lt", "le", "gt", "ge", "clamp"}

    def ndim(value):
        return len(getattr(value, "shape", ()))

    def column(value, j):
        if isinstance(value, _Stacked):
            return value.columns[j]
        return value[:, j] if ndim(value) == 2 else value

    trigonometry = {}  # id(x) -> (x, (sin x, cos x)): a sin and a cos of one x computed once
    uniform = {}  # id(v) -> (v, s): a column v (N,) each of whose elements is the scalar s
    shifted = {}  # id(x) -> (x, a, s): x = a + s, a column a (N,) shifted by a scalar s

    def scalar(value):
        """The scalar that ``value`` is, or is a column of, or None."""
        if ndim(value) == 0:
            return value
        entry = uniform.get(id(value))
        return entry[1] if entry is not None and entry[0] is value else None

    def trig(x):
        """``(sin x, cos x)`` of a float64 ``x``, of a column shifted by a scalar from the column's."""
        entry = trigonometry.get(id(x))
        if entry is None or entry[0] is not x:
            shift = shifted.get(id(x))
            if shift is not None and shift[0] is x:  # sin(a + s) = sin a cos s + cos a sin s
                (sin_a, cos_a), (sin_s, cos_s) = trig(shift[1]), sincos(jnp, shift[2])
                pair = sin_a * cos_s + cos_a * sin_s, cos_a * cos_s - sin_a * sin_s
            else:
                pair = tuple(_stored(jnp, v) for v in sincos(jnp, x))
            entry = trigonometry[id(x)] = x, pair
        return entry[1]

    def note(primitive, params, values, out):
        """``out`` of ``primitive`` on ``values`` noted as uniform or shifted where it is."""
        if ndim(out) != 1 or out.shape[0] < 2:
            return
        name = primitive.name
        if name == "broadcast_in_dim" and ndim(values[0]) == 0:
            uniform[id(out)] = out, values[0]
            return
        if name not in elementwise:
            return
        scalars = [scalar(v) for v in values]
        if all(s is not None for s in scalars):
            if any(ndim(v) == 1 for v in values):
                uniform[id(out)] = out, apply(primitive, params, scalars)[0]
            return
        if name in ("add", "sub") and out.dtype == jnp.float64 and ndim(values[0]) == 1 \
                and scalars[0] is None and scalars[1] is not None:
            shifted[id(out)] = out, values[0], scalars[1] if name == "add" else -scalars[1]

    def apply(primitive, params, values):
        if primitive.name in ("sin", "cos") and values[0].dtype == jnp.float64:
            return [trig(values[0])[primitive.name == "cos"]]
        outs = primitive.bind(*values, **params)
        if primitive.name in ("sin", "cos"):  # float32's: XLA's polynomial, copied like fdlibm's
            return [_stored(jnp, outs)]
        if not primitive.multiple_results:
            note(primitive, params, values, outs)
        return outs if primitive.multiple_results else [outs]

    def lazily(primitive, params, values):
        """The outputs of one equation on stacked columns, or None (then it gets whole arrays)."""
        if not values:
            return None
        name, first = primitive.name, values[0]
        if name == "stack" and params["axis"] in (1, -1) and all(ndim(v) == 1 for v in values) \
                and len(values) <= _WIDEST:
            return [_Stacked(values)]
        if name == "concatenate" and params["dimension"] == 1 and all(ndim(v) == 2 for v in values) \
                and sum(v.shape[1] for v in values) <= _WIDEST:
            return [_Stacked([column(v, j) for v in values for j in range(v.shape[1])])]
        if not isinstance(first, _Stacked):
            if (name == "broadcast_in_dim" and ndim(first) == 2 and first.shape[1] == 1
                    and tuple(params["broadcast_dimensions"]) == (0, 1) and len(params["shape"]) == 2
                    and params["shape"][0] == first.shape[0] and 0 < params["shape"][1] <= _WIDEST):
                return [_Stacked([first[:, 0]] * params["shape"][1])]
            if name not in elementwise or not any(isinstance(v, _Stacked) for v in values):
                return None
        if name == "unstack" and params["axis"] in (1, -1):
            return list(first.columns)
        if name == "slice":
            (start0, start1), (limit0, limit1) = params["start_indices"], params["limit_indices"]
            whole_rows = (start0, limit0) == (0, first.shape[0])
            if whole_rows and limit1 > start1 and params["strides"] in (None, (1, 1)):
                return [_Stacked(first.columns[start1:limit1])]
            return None
        if name == "squeeze" and tuple(params["dimensions"]) == (1,):
            return [first.columns[0]]
        if name == "reduce_and" and tuple(params["axes"]) == (1,):
            total = first.columns[0]
            for c in first.columns[1:]:
                total = total & c
            return [total]
        if name in elementwise:
            m = next(v for v in values if isinstance(v, _Stacked)).shape[1]
            return [_Stacked([apply(primitive, params, [column(v, j) for v in values])[0] for j in range(m)])]
        return None

    def evaluate(jaxpr, consts, *args, inline=False):
        env = dict(zip(jaxpr.constvars, consts))
        env.update(zip(jaxpr.invars, args))

        def read(var):
            return var.val if isinstance(var, Literal) else env[var]

        for eqn in jaxpr.eqns:
            values = [read(v) for v in eqn.invars]
            primitive, params = eqn.primitive, eqn.params
            outs = lazily(primitive, params, values)
            if outs is None and primitive.name in ("pjit", "jit"):
                inner = params["jaxpr"]
                outs = evaluate(inner.jaxpr, inner.consts, *values, inline=True)
            elif outs is None:
                values = [v.array(jnp) if isinstance(v, _Stacked) else v for v in values]
                params = {k: rewrite(v) for k, v in params.items()}
                if primitive.name == "scan" and STAGES_SCOPE in str(eqn.source_info.name_stack):
                    params["unroll"] = params["length"]
                outs = apply(primitive, params, values)
            env.update(zip(eqn.outvars, outs))
        outs = [read(v) for v in jaxpr.outvars]
        return outs if inline else [v.array(jnp) if isinstance(v, _Stacked) else v for v in outs]

    def rewrite(value):
        if isinstance(value, ClosedJaxpr):
            avals = [jax.ShapeDtypeStruct(a.shape, a.dtype, weak_type=a.weak_type) for a in value.in_avals]
            return jax.make_jaxpr(lambda *args: evaluate(value.jaxpr, value.consts, *args))(*avals)
        if isinstance(value, tuple) and value and all(isinstance(v, ClosedJaxpr) for v in value):
            return tuple(rewrite(v) for v in value)
        return value

    def vectorised(*args):
        closed, shape = jax.make_jaxpr(function, return_shape=True)(*args)
        try:
            outs = evaluate(closed.jaxpr, closed.consts, *jax.tree_util.tree_leaves(args))
        finally:
            trigonometry.clear()
            uniform.clear()
            shifted.clear()
        return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(shape), outs)

    return vectorised


#: The precisions of :func:`simulate_batch_jax`'s ``dtype``.
DTYPES = ("float64", "float32")


#: The fewest boat-steps (boats times steps) of a run on a CPU that :func:`simulate_batch_jax` compiles
#: through :func:`_vectorised` by default.  On 2 cores its program of the Fig. 4 closed loop saves 0.7 us
#: (sampled controller) to 0.9 us (continuous) a boat-step at N = 10,000 (``benchmarks/speed.py``, load
#: 1.6 to 1.9: 0.11 and 0.20 us against 0.79 and 1.08 us), about 3 s at this size, and takes 1 to 3 s longer
#: to compile, which JAX's persistent cache pays once per machine.
VECTORISE_FROM = 2**22


def simulate_batch_jax(model, boat, state0, *, dtype: str = "float64", vectorise: bool | None = None,
                       **options) -> BatchResult:
    """:func:`sailsim.sim.batch.simulate_batch` (same keyword arguments and defaults), compiled with JAX.

    The parameters (boat, environment, wind, current, the controller's and sensors' numbers) are arguments
    of the compiled function, not constants in it: a later call with the same options, shapes and
    controller type reuses the compiled code (a sweep's chunks of equal size compile once).

    ``dtype``: ``"float64"`` (the NumPy engine's numbers to rounding) or ``"float32"``: every array and
    operation in single precision (relative rounding 6e-8 instead of 1e-16; the result's arrays are
    float64 all the same).  Over the Fig. 4 closed loop (5 s, dt = 0.05 s) the states move by about 1e-6
    (m, rad, m/s); keep float64 for long runs, where ``t`` (s) itself loses resolution (6e-8 t: 0.6 ms at
    10,000 s) and positions far from the origin (6e-8 |x|), for convergence and order studies (the
    step's error must stay above rounding) and with ``sensors`` (their noise is hashed in 64-bit
    integers: refused).  The boats are split across the default backend's devices when it has several
    (module docstring) and their number divides N.

    ``vectorise``: compile through :func:`_vectorised` (module docstring); ``None`` does so on a CPU for a
    run of at least ``VECTORISE_FROM`` boat-steps, where its faster steps pay for its longer compilation.
    """
    if dtype not in DTYPES:
        raise ValueError(f"dtype {dtype!r}: expected one of {', '.join(DTYPES)}")
    jax = _jax()
    engine = _Engine(model, boat, state0, **{**simulate_batch.__kwdefaults__, **options})
    if dtype == "float32" and engine.sensors is not None:
        raise ValueError("dtype 'float32' cannot run sensors: their noise is hashed in 64-bit integers "
                         "(use dtype 'float64')")
    leaves: list = []
    # float32: the foils traced (the look-ups' tables are float64 NumPy arrays)
    skeleton = _split(tuple(getattr(engine, name) for name in _DATA), leaves, dtype == "float64")
    static = tuple((name, value) for name, value in vars(engine).items() if name not in _DATA)
    if vectorise is None:
        vectorise = jax.default_backend() == "cpu" and engine.count * engine.n_steps >= VECTORISE_FROM
    run = _compiled(static, skeleton, bool(vectorise))
    with jax.enable_x64(dtype == "float64"), warnings.catch_warnings():
        # float32: the engine's explicit float64 (clipped commands) is float32 too, as asked
        warnings.filterwarnings("ignore", message="Explicitly requested dtype", category=UserWarning)
        outputs = run(*_placed(jax, leaves, np.asarray(state0, dtype=dtype), engine.count))
    history, final, sums, failed, t_failed, bad_time = jax.tree_util.tree_map(_numpy, outputs)
    history = history if engine.n_rows else stack_rows([], final)
    return engine.result(history, final[:2], final[2], list(sums), failed, t_failed, bad_time)


def _placed(jax, leaves: list, state0: np.ndarray, count: int):
    """``(leaves, state0)`` on the default backend's devices: one device as they are; several (k of them,
    k the most that divides ``count``) with the arrays of ``count`` rows split by rows among them, the
    others copied to each.  Placement is a hint to XLA, not a change of the computation: each device runs
    the loop on its rows, as one XLA program partitioned by rows."""
    devices = jax.devices()
    k = max((k for k in range(1, len(devices) + 1) if count % k == 0), default=1)
    if k == 1:
        return leaves, state0
    sharding = jax.sharding
    mesh = sharding.Mesh(np.array(devices[:k]), ("boats",))
    rows, copied = sharding.NamedSharding(mesh, sharding.PartitionSpec("boats")), sharding.NamedSharding(
        mesh, sharding.PartitionSpec())

    def place(value):
        return jax.device_put(value, rows if np.ndim(value) and np.shape(value)[0] == count else copied)

    return [place(leaf) for leaf in leaves], place(state0)


def _numpy(value) -> np.ndarray:
    """A JAX result as a NumPy array, floats as float64 (a float32 run's too)."""
    value = np.asarray(value)
    return value.astype(float) if np.issubdtype(value.dtype, np.floating) else value

"""Parameter sweeps: a base scenario and axes over its fields, their product run in batches, resumable.

A sweep file (TOML) names a base scenario and one ``[[axis]]`` table per swept field::

    base = "scenario.toml"        # relative to this file
    dt = 0.05                     # optional: the batched engine's RK4 step, s (default 0.05)
    [[axis]]
    field = "wind.direction"      # any scenario field, dotted: "boat.hull.m", "control.k1", "initial.u"
    values = [0.0, 0.5, 1.0]      # or: start, stop, num (evenly spaced, both ends included)
    [[axis]]                      #     or: low, high, num, seed (num uniform draws)
    field = "wind.speed"
    values = [3.0, 5.0]

The cases are the product of the axes, case 0 first, the last axis varying fastest.  Each case is the
base scenario, resolved (every default written, the boat inline), with its fields replaced and read back
through :func:`sailsim.io.scenario_reader` (the checks of :func:`sailsim.io.scenario_from_dict`, the parts
that no axis sweeps read once per chunk), so a bad field or value is an :class:`sailsim.io.InputError`
naming the sweep file, the field, the value and its unit.  Every value of every axis is checked when the
sweep is loaded (its numbers by the smallest and the largest: each check of a field is an interval), and
so is the step: ``dt`` no longer than ``t_final`` and at most ``[solver] max_steps`` steps of it in a run.
An axis holds at most :data:`MAX_AXIS_VALUES` values, a sweep at most :data:`MAX_CASES` cases.

Cases run in chunks of ``chunk_size`` consecutive cases; in a chunk, the cases of equal
:func:`sailsim.sim.scenarios.batch_key` run as one batch of the fixed-step engine (RK4, step ``dt``,
summaries only; missions and time-varying wind and current too), the others one by one with
:func:`sailsim.sim.simulate` (durations or sample periods that are not multiples of ``dt``):
:class:`SweepReport` says how many and why.

Results: ``DIR/results.csv``, one row per case, rows appended (and synced to disk) as chunks finish:
``case``, the swept values (each column named by its dotted field), ``final_speed`` (speed over ground
at ``t_final``, m/s), ``mean_speed`` (its mean over the last quarter of the run, m/s),
``final_heading_error`` (``psi - psi_r`` at ``t_final`` wrapped to ``[-pi, pi)``, rad; NaN where no heading
is held) and ``success`` (1, or 0 where the run failed: a non-finite state or a solver failure).

Each chunk is one call of :func:`run_chunk`, which builds its scenarios and runs them: in this process,
or as one Dask task on a cluster (``scheduler``, :mod:`sailsim.analysis.sweep_dask`).  Either way this
process writes the chunks in chunk order.  A chunk that raises is tried once more; one that fails
twice gets rows with its cases and swept values, ``nan`` figures and ``success = 0``, and its reason
in the manifest's ``failed_chunks``; the other chunks go on.

Resuming: ``DIR/sweep.json`` records the sweep's digest (of the resolved base scenario, the axes' values
and ``dt``), the chunk size, the backend, the chunks done, the length of ``results.csv`` after them and
the failed chunks; it is replaced atomically after each chunk.  A rerun on the same ``DIR`` (in-process
or on any cluster) checks the manifest and that those first bytes of ``results.csv`` hold exactly the
header and the rows of the chunks done, truncates the file to them (dropping the rows of a chunk cut
short) and goes on with the next chunk, so an interrupted and resumed sweep writes the file an
uninterrupted one writes.  A damaged manifest or results file (truncated, keys missing, counts that do
not match) is an :class:`InputError` that names it and changes nothing; a changed sweep (digest), chunk
size or backend is refused: remove ``DIR`` to start again.  ``DIR/sweep.lock`` keeps a second process
off the same ``DIR`` while one runs (an operating-system lock, freed when its process ends).

Once every chunk is done, ``formats`` (:mod:`sailsim.analysis.sweep_formats`) write the same table as
Parquet or NetCDF.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import io as _io
import json
import math
import os
import tomllib
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..io import (
    MISSING,
    InputError,
    as_real,
    from_table,
    load_scenario,
    read_toml,
    scenario_reader,
    scenario_to_toml,
)
from ..params import param
from ..physics.frames import wrap_angle
from ..sim import simulate, simulate_scenarios
from ..sim.diagnostics import diagnostics
from ..sim.scenarios import BACKENDS, batch_key, unbatchable

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_TASK_CHUNK_SIZE",
    "MAX_AXIS_VALUES",
    "MAX_CASES",
    "SUMMARY_COLUMNS",
    "SUMMARY_UNITS",
    "TRIES",
    "Axis",
    "Sweep",
    "SweepReport",
    "ChunkRows",
    "ChunkFailure",
    "load_sweep",
    "case_values",
    "case_scenario",
    "case_reader",
    "chunk_cases",
    "csv_cell",
    "run_chunk",
    "run_sweep",
]

#: The batched engine's step (s) unless the sweep file sets ``dt``.
DEFAULT_DT = 0.05
#: Cases per chunk unless asked otherwise, in this process: one batch this big runs its boat-steps 1.3
#: to 1.5 times faster than batches of 1,000 (docs/sweeps.md).
DEFAULT_CHUNK_SIZE = 5000
#: ... and on a Dask cluster: several chunks per worker balance the load and lose little with a worker.
DEFAULT_TASK_CHUNK_SIZE = 1000
#: The figures of each case, after the swept values.
SUMMARY_COLUMNS = ("final_speed", "mean_speed", "final_heading_error", "success")
#: Their units ("1": dimensionless).
SUMMARY_UNITS = {"final_speed": "m/s", "mean_speed": "m/s", "final_heading_error": "rad", "success": "1"}

#: The most values of one axis (held in memory, and hashed into the digest) and the most cases of a sweep
#: (a row of ``results.csv`` each, about 100 bytes).
MAX_AXIS_VALUES = 10**6
MAX_CASES = 10**9

_SOURCES = {"values": ("values",), "start": ("start", "stop", "num"), "low": ("low", "high", "num", "seed")}


@dataclass(frozen=True)
class Axis:
    """One swept field: its dotted name and its values (as TOML gives them: numbers, strings, arrays)."""

    field: str
    values: tuple


@dataclass(frozen=True)
class Sweep:
    """A loaded sweep: its file, the resolved base scenario (as a TOML table), the axes and ``dt`` (s)."""

    path: Path
    base: dict
    axes: tuple[Axis, ...]
    dt: float

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(axis.values) for axis in self.axes)

    def __len__(self) -> int:
        return math.prod(self.shape)

    @property
    def digest(self) -> str:
        """SHA-256 of what the results depend on: the resolved base, the axes and ``dt``."""
        text = json.dumps(
            [self.base, [[a.field, list(a.values)] for a in self.axes], self.dt], sort_keys=True
        )
        return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class SweepReport:
    """What :func:`run_sweep` did: ``cases`` in ``chunks``, of which ``skipped`` were done before; of the
    cases run now, ``batched`` in the batched engine, ``single`` (reason -> count) one by one, and
    ``failed`` the runs that failed (``success = 0``); ``failed_chunks``: every chunk of the sweep (this
    run's and earlier runs') that failed twice, as ``{"chunk", "cases": [first, last], "reason"}``."""

    cases: int
    chunks: int
    skipped: int
    batched: int
    single: dict[str, int]
    failed: int
    failed_chunks: tuple[dict, ...] = ()


# ---------------------------------------------------------------------------------------------- loading


@dataclass(frozen=True)
class _AxisTable:
    """An ``[[axis]]`` table as written: ``field`` and one of ``values``; ``start, stop, num``;
    ``low, high, num, seed`` (``values`` holds any TOML values: checked by the scenario's own fields)."""

    field: str = param(unit="-", doc="the swept scenario field, dotted", required=True)
    values: list | None = param(None, unit="-", doc="the field's values")
    start: float | None = param(None, unit="SI", check="any", doc="first of num evenly spaced values")
    stop: float | None = param(None, unit="SI", check="any", doc="last of num evenly spaced values")
    low: float | None = param(None, unit="SI", check="any", doc="low end of num uniform draws")
    high: float | None = param(None, unit="SI", check="any", doc="high end of num uniform draws")
    num: int | None = param(None, unit="1", check="positive", doc="number of values")
    seed: int | None = param(None, unit="-", check="seed", doc="seed of the uniform draws")


@dataclass(frozen=True)
class _SweepTable:
    """A sweep file as written (its ``[[axis]]`` tables read one by one into :class:`_AxisTable`)."""

    base: str = param(unit="-", doc="the base scenario file, relative to the sweep file", required=True)
    dt: float = param(DEFAULT_DT, unit="s", check="positive", doc="the batched engine's step")
    axis: list | None = param(None, unit="-", doc="[[axis]] tables")


def _axis(table: Any, file: str, path: str) -> Axis:
    """One ``[[axis]]`` table as an :class:`Axis` (its values listed, evenly spaced or drawn)."""
    given = {"values": table.get("values")} if isinstance(table, dict) else {}
    axis = from_table(_AxisTable, table, file, path, given=given)
    sources = [(name, keys) for name, keys in _SOURCES.items()
               if any(getattr(axis, key) is not None for key in keys if key != "num")]
    used = {key for _, keys in sources for key in keys}
    if len(sources) != 1 or any(getattr(axis, k) is not None for k in ("num", "seed") if k not in used):
        raise InputError(file, problem=f"table [{path}]", expected="field and one of: values = [...]; "
                                                                  "start, stop, num; low, high, num, seed")
    name, keys = sources[0]
    for key in keys:
        if getattr(axis, key) is None:
            raise InputError(file, f"{path}.{key}", MISSING, f"a value, with {', '.join(keys)}")
    size = len(axis.values) if isinstance(axis.values, list) else axis.num
    if size is not None and size > MAX_AXIS_VALUES:
        raise InputError(file, f"{path}.{'values' if name == 'values' else 'num'}", axis.values or axis.num,
                         f"at most {MAX_AXIS_VALUES} values (an axis's values are held in memory)")
    if name == "values":
        if not isinstance(axis.values, list) or not axis.values:
            raise InputError(file, f"{path}.values", axis.values, "a non-empty array of the field's values")
        return Axis(axis.field, tuple(axis.values))
    first, last = ("start", "stop") if name == "start" else ("low", "high")
    low, high = getattr(axis, first), getattr(axis, last)
    if name == "low" and high < low:
        raise InputError(file, f"{path}.high", high, f"a number >= low = {low!r}")
    if not math.isfinite(high - low):
        raise InputError(file, f"{path}.{last}", high,
                         f"a number within a float's range of {first} = {low!r} ({last} - {first} finite)")
    if name == "start":
        values = np.linspace(low, high, axis.num)
    else:
        values = np.random.default_rng(axis.seed).uniform(low, high, axis.num)
    return Axis(axis.field, tuple(values.tolist()))


def _replaced(table: dict, field: str, value: Any, file: str, path: str) -> dict:
    """``table`` with its dotted ``field`` set to ``value`` (the tables on the way copied, not changed);
    ``path`` names the field's key in the sweep file for errors."""
    keys = field.split(".")

    def put(inner: dict, depth: int) -> dict:
        key = keys[depth]
        if depth == len(keys) - 1:
            return {**inner, key: value}
        below = inner.get(key, {})
        if not isinstance(below, dict):
            raise InputError(file, path, field, f"a dotted scenario field ({'.'.join(keys[:depth + 1])!r} is "
                                                "not a table)")
        return {**inner, key: put(below, depth + 1)}

    return put(table, 0)


def _reader(sweep_file: str, base_dir: Path, axes):
    """The reader of the case tables of ``axes`` (:func:`sailsim.io.scenario_reader`): the parts of the
    scenario that no axis sweeps read once."""
    return scenario_reader(sweep_file, base_dir, {axis.field.split(".")[0] for axis in axes})


def _scenario(base: dict, axes, values, file: str, read):
    """The scenario of ``base`` (a resolved scenario table) with the fields of ``axes`` set to ``values``,
    read by ``read`` (:func:`_reader` of these axes)."""
    table = base
    for i, (axis, value) in enumerate(zip(axes, values)):
        table = _replaced(table, axis.field, value, file, f"axis[{i}].field")
    return read(table)


def load_sweep(path: str | Path) -> Sweep:
    """The sweep of a sweep file (module docstring), its base scenario loaded, every axis value and the step
    ``dt`` checked.

    Errors in the sweep file (and in each axis value) raise :class:`InputError` naming the sweep file;
    errors in the base scenario name the base file.
    """
    path = Path(path)
    file = str(path)
    data = read_toml(path)
    sweep = from_table(_SweepTable, data, file, given={"axis": data.get("axis")})
    tables = sweep.axis
    if not isinstance(tables, list) or not tables:
        raise InputError(file, "axis", MISSING if tables is None else tables, "one or more [[axis]] tables")
    if not (path.parent / sweep.base).is_file():
        raise InputError(file, "base", sweep.base, f"the path of an existing scenario file, relative to "
                                                   f"{path.parent}")
    base_scenario = load_scenario(path.parent / sweep.base)
    base = tomllib.loads(scenario_to_toml(base_scenario))
    axes: list[Axis] = []
    for i, table in enumerate(tables):
        axis = _axis(table, file, f"axis[{i}]")
        if axis.field in {a.field for a in axes}:
            raise InputError(file, f"axis[{i}].field", axis.field, "a field no other axis sweeps")
        axes.append(axis)
    cases = math.prod(len(axis.values) for axis in axes)
    if cases > MAX_CASES:
        raise InputError(file, "axis", f"{' x '.join(str(len(a.values)) for a in axes)} = {cases} cases",
                         f"at most {MAX_CASES} cases (results.csv holds a row of about 100 bytes per case)")
    if not any(axis.field in _STEP_FIELDS for axis in axes):
        problem = _step_problem(base_scenario, sweep.dt)
        if problem:
            raise InputError(file, "dt", sweep.dt, f"a step {problem}")
    for axis in axes:
        read = _reader(file, path.parent, (axis,))
        for value in _representatives(axis.values):  # alone on the base: the field's check, unit and range
            scenario = _scenario(base, (axis,), (value,), file, read)
            problem = _step_problem(scenario, sweep.dt) if axis.field in _STEP_FIELDS else None
            if problem:
                raise InputError(file, axis.field, value,
                                 f"a value with which the sweep's dt = {sweep.dt!r} s is a step {problem}")
    return Sweep(path=path, base=base, axes=tuple(axes), dt=sweep.dt)


def _representatives(values: tuple) -> list:
    """The values of an axis that stand for all of them in the checks: every value that is not a finite
    number, and the smallest and largest of those that are (every check of a scenario field is an
    interval in that field, the others held, so they pass for every number between if they pass)."""
    finite = [as_real(v) is not None and math.isfinite(v) for v in values]
    numbers = [v for v, number in zip(values, finite) if number]
    others = [v for v, number in zip(values, finite) if not number]
    return others + ([min(numbers), max(numbers)] if numbers else [])


#: The fields that decide whether the sweep's step fits a run.
_STEP_FIELDS = ("t_final", "solver.max_steps")


def _step_problem(scenario, dt: float) -> str | None:
    """What is wrong with the batched engine's step ``dt`` (s) for the run of ``scenario``, or None: a step
    longer than the run, or more steps than the run's budget ``[solver] max_steps``."""
    t_final, budget = scenario.t_final, scenario.solver.max_steps
    if dt > t_final:
        return f"<= t_final = {t_final!r} s"
    if t_final / dt > budget:
        return (f">= {t_final / budget:.3g} s: the run of t_final = {t_final:g} s would have more steps of "
                f"dt than its budget of solver.max_steps = {budget}")
    return None


def case_values(sweep: Sweep, index: int) -> list:
    """The swept values of case ``index``, one per axis (the last axis varying fastest)."""
    return [axis.values[d] for axis, d in zip(sweep.axes, np.unravel_index(index, sweep.shape))]


def case_scenario(sweep: Sweep, index: int, read=None):
    """The scenario of case ``index`` (``0 <= index < len(sweep)``, the last axis varying fastest) and its
    swept values; ``read``: the :func:`case_reader` of ``sweep`` to build many cases with (its parts
    that no axis sweeps read once), by default a new one."""
    values = case_values(sweep, index)
    read = read or case_reader(sweep)
    return _scenario(sweep.base, sweep.axes, values, str(sweep.path), read), values


def case_reader(sweep: Sweep):
    """What reads the case tables of ``sweep`` into scenarios (:func:`case_scenario`)."""
    return _reader(str(sweep.path), sweep.path.parent, sweep.axes)


# ---------------------------------------------------------------------------------------------- running


def csv_cell(value: Any) -> str:
    """A CSV cell: floats by ``repr`` (exact), strings as they are, anything else as JSON."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        return json.dumps(value)
    return value if isinstance(value, str) else repr(value)


def _single_summary(scenario) -> tuple[float, float, float, bool]:
    """``final_speed, mean_speed, final_heading_error, success`` of a run of :func:`sailsim.sim.simulate`."""
    result = simulate(scenario)
    t, speed = result.t, result["speed"]
    last = t > 0.75 * scenario.t_final + 1e-9  # the last quarter (3 T / 4, T], as the batched runs average
    error = (
        float(wrap_angle(result["psi"][-1] - result["psi_ref"][-1]))
        if "psi_ref" in result.names
        else math.nan
    )
    return float(speed[-1]), float(np.mean(speed[last])), error, result.success


def _batch_summaries(scenarios, dt: float, backend: str) -> list[tuple[float, float, float, bool]]:
    """The same figures for scenarios of one batch key, run as one batch."""
    batch = simulate_scenarios(scenarios, dt=dt, backend=backend, check=False)  # made by the loader
    t_final = scenarios[0].t_final
    at_end = diagnostics(batch.model, batch.final, batch.wind_at(t_final), batch.current_at(t_final))
    psi_ref = batch.final_outputs.get("psi_ref", np.full(len(scenarios), math.nan))  # NaN: no heading held
    errors = wrap_angle(batch.final[:, 2] - psi_ref)
    speeds = batch.means["speed"]
    return [(float(at_end["speed"][k]), float(speeds[k]), float(errors[k]), bool(batch.success[k]))
            for k in range(len(scenarios))]


def chunk_cases(chunk: int, size: int, total: int) -> range:
    """The case indices of chunk ``chunk`` (``size`` cases a chunk, ``total`` cases in all)."""
    return range(chunk * size, min((chunk + 1) * size, total))


@dataclass(frozen=True)
class ChunkRows:
    """A finished chunk: its result rows (CSV cells, in case order) and the cases it ran one by one
    (reason -> count)."""

    rows: list[list[str]]
    single: dict[str, int]


@dataclass(frozen=True)
class ChunkFailure:
    """A chunk that raised on both of its tries: the last error, on one line."""

    reason: str


def failure_reason(error: BaseException) -> str:
    """``error`` as one line: its type and message."""
    return " ".join(f"{type(error).__name__}: {error}".split())


def run_chunk(sweep: Sweep, indices: range, backend: str) -> ChunkRows:
    """The result rows of the cases ``indices``, in order, built and run in this process: the unit of
    work of a sweep, in-process or as one Dask task (:mod:`sailsim.analysis.sweep_dask`)."""
    read = case_reader(sweep)
    cases = [case_scenario(sweep, i, read) for i in indices]
    single: Counter = Counter()
    summaries: dict[int, tuple] = {}
    groups: dict[tuple, list[int]] = {}
    for k, (scenario, _) in enumerate(cases):
        reason = unbatchable(scenario, sweep.dt)
        if reason:
            single[reason] += 1
            summaries[k] = _single_summary(scenario)
        else:
            groups.setdefault(batch_key(scenario), []).append(k)
    for members in groups.values():
        summaries.update(zip(members, _batch_summaries([cases[k][0] for k in members], sweep.dt, backend)))
    rows = []
    for k, i in enumerate(indices):
        final_speed, mean_speed, error, success = summaries[k]
        rows.append([str(i), *map(csv_cell, cases[k][1]), repr(final_speed), repr(mean_speed), repr(error),
                     str(int(success))])
    return ChunkRows(rows, dict(single))


def _failed_rows(sweep: Sweep, indices: range) -> list[list[str]]:
    """The rows of a failed chunk: its cases and swept values, ``nan`` figures and ``success = 0``."""
    nan = repr(math.nan)
    return [[str(i), *map(csv_cell, case_values(sweep, i)), nan, nan, nan, "0"] for i in indices]


#: Tries of a chunk before it is recorded as failed (in-process; on Dask, its ``retries`` + 1).
TRIES = 2


def _in_process(sweep: Sweep, chunks: range, size: int, backend: str):
    """``(chunk, ChunkRows | ChunkFailure)`` for each of ``chunks`` in order, run in this process."""
    for chunk in chunks:
        indices = chunk_cases(chunk, size, len(sweep))
        for _ in range(TRIES):
            try:
                outcome = run_chunk(sweep, indices, backend)
                break
            except Exception as error:  # a chunk that fails is recorded, and the sweep goes on
                outcome = ChunkFailure(failure_reason(error))
        yield chunk, outcome


def _csv(rows) -> bytes:
    text = _io.StringIO()
    csv.writer(text, lineterminator="\n").writerows(rows)
    return text.getvalue().encode()


def _header(sweep: Sweep) -> list[str]:
    return ["case", *(a.field for a in sweep.axes), *SUMMARY_COLUMNS]


def _write_json(path: Path, data: dict) -> None:
    """Replace ``path`` by ``data`` atomically (a synced temporary file renamed over it)."""
    temporary = path.with_suffix(".tmp")
    with temporary.open("w") as handle:
        json.dump(data, handle, indent=1)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


@contextlib.contextmanager
def _locked(out: Path):
    """Hold ``out/sweep.lock`` for the block: an advisory lock of the operating system (``flock`` on
    POSIX, ``msvcrt.locking`` on Windows, each imported only there), released when the process ends
    however it ends, so a killed run leaves no stale lock.  A second holder gets an :class:`InputError`."""
    with (out / "sweep.lock").open("a+b") as handle:
        if os.name == "nt":
            import msvcrt
            lock = functools.partial(msvcrt.locking, handle.fileno(), msvcrt.LK_NBLCK, 1)
            unlock = functools.partial(msvcrt.locking, handle.fileno(), msvcrt.LK_UNLCK, 1)
        else:
            import fcntl
            lock = functools.partial(fcntl.flock, handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            unlock = functools.partial(fcntl.flock, handle, fcntl.LOCK_UN)
        handle.seek(0)  # msvcrt locks bytes from the position: always the first
        try:
            lock()
        except OSError:
            raise InputError(out, problem="another sweep is running into this directory") from None
        try:
            yield
        finally:
            handle.seek(0)
            unlock()


#: The manifest's keys -> their JSON types.
_MANIFEST_KEYS = {"sweep": str, "digest": str, "cases": int, "chunk_size": int, "backend": str, "dt": float,
                  "chunks_done": int, "results_bytes": int}


def _damaged(path: Path, out: Path, what: str) -> InputError:
    return InputError(path, problem=f"damaged: {what}; remove {out} (or choose another --out) to start again")


def _failures_valid(failures) -> bool:
    """Whether ``failures`` is the manifest's array of failed chunks."""
    def valid(f) -> bool:
        return (isinstance(f, dict) and isinstance(f.get("chunk"), int) and isinstance(f.get("reason"), str)
                and isinstance(f.get("cases"), list) and len(f["cases"]) == 2
                and all(isinstance(c, int) for c in f["cases"]))
    return isinstance(failures, list) and all(map(valid, failures))


def _read_manifest(out: Path, sweep: Sweep) -> dict:
    """``out/sweep.json``, each key checked: present, of its type and range, and of this sweep."""
    path = out / "sweep.json"
    try:
        manifest = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as error:
        raise _damaged(path, out, f"not the JSON object a sweep writes ({error})") from None
    if not isinstance(manifest, dict):
        raise _damaged(path, out, f"not the JSON object a sweep writes (a {type(manifest).__name__})")
    for key, kind in _MANIFEST_KEYS.items():
        value = manifest.get(key, MISSING)
        if isinstance(value, bool) or not isinstance(value, (int, float) if kind is float else kind):
            raise _damaged(path, out, f"field '{key}' = {value!r}, expected a JSON {kind.__name__}")
    if manifest["digest"] != sweep.digest:
        raise InputError(path, problem=f"holds the results of another sweep (the sweep file or its base "
                                       f"scenario changed): remove {out} or choose another --out")
    chunks = math.ceil(len(sweep) / max(manifest["chunk_size"], 1))
    checks = {"cases": (manifest["cases"] == len(sweep), f"{len(sweep)}, the sweep's number of cases"),
              "chunk_size": (manifest["chunk_size"] >= 1, "an integer >= 1"),
              "backend": (manifest["backend"] in BACKENDS, f"one of {', '.join(BACKENDS)}"),
              "chunks_done": (0 <= manifest["chunks_done"] <= chunks,
                              f"an integer from 0 to {chunks}, the number of chunks"),
              "failed_chunks": (_failures_valid(manifest.get("failed_chunks", [])),
                                "an array of {\"chunk\", \"cases\": [first, last], \"reason\"}")}
    for key, (good, expected) in checks.items():
        if not good:
            raise _damaged(path, out, f"field '{key}' = {manifest.get(key)!r}, expected {expected}")
    return manifest


def _check_results(results: Path, out: Path, sweep: Sweep, manifest: dict) -> None:
    """That the first ``results_bytes`` of ``results.csv`` hold the header and exactly the rows of the
    chunks done, cases 0, 1, ... in order (so a resumed sweep writes one row per case)."""
    if not results.is_file():
        raise _damaged(results, out, f"missing, with {manifest['chunks_done']} chunks done in sweep.json")
    limit, size = manifest["results_bytes"], results.stat().st_size
    if size < limit:
        raise _damaged(results, out, f"cut short: {size} bytes, sweep.json records {limit}")
    expected = min(manifest["chunks_done"] * manifest["chunk_size"], len(sweep))
    header = _header(sweep)

    def lines(handle):  # the first `limit` bytes, line by line (csv joins quoted newlines)
        left = limit
        for line in handle:
            yield line[:left].decode()
            left -= len(line)
            if left <= 0:
                return

    def intact(reader) -> bool:
        if next(reader, None) != header:
            return False
        count = 0
        for row in reader:
            if len(row) != len(header) or row[0] != str(count):
                return False
            count += 1
        return count == expected

    with results.open("rb") as handle:
        try:
            good = intact(csv.reader(lines(handle)))
        except (UnicodeDecodeError, csv.Error):
            good = False
        handle.seek(max(limit - 1, 0))
        good = good and handle.read(1) == b"\n"
    if not good:
        raise _damaged(results, out, f"its first {limit} bytes (as sweep.json records) are not the header "
                                     f"and the {expected} rows of the {manifest['chunks_done']} chunks done")


def _start(sweep: Sweep, out: Path, chunk_size: int | None, backend: str | None, scheduled: bool) -> dict:
    """The manifest to go on from: the stored one (checked against this sweep and ``results.csv``) or a new
    one (its chunks of the default size for a run here or, ``scheduled``, on a cluster), with
    ``results.csv`` truncated to its rows or started with its header."""
    manifest_path, results = out / "sweep.json", out / "results.csv"
    if manifest_path.exists():
        manifest = _read_manifest(out, sweep)
        for key, given in (("chunk_size", chunk_size), ("backend", backend)):
            if given is not None and given != manifest[key]:
                raise InputError(manifest_path, key, given, f"{manifest[key]!r}, that of the run to resume "
                                                            f"(or remove {out} to start again)")
        _check_results(results, out, sweep, manifest)
        os.truncate(results, manifest["results_bytes"])
        return {"failed_chunks": [], **manifest}
    if results.exists():
        raise InputError(
            results, problem=f"exists without {manifest_path.name}: remove it or choose another --out"
        )
    header = _csv([_header(sweep)])
    results.write_bytes(header)
    manifest = {"sweep": str(sweep.path), "digest": sweep.digest, "cases": len(sweep),
                "chunk_size": chunk_size or (DEFAULT_TASK_CHUNK_SIZE if scheduled else DEFAULT_CHUNK_SIZE),
                "backend": backend or "numpy", "dt": sweep.dt,
                "chunks_done": 0, "results_bytes": len(header), "failed_chunks": []}
    _write_json(manifest_path, manifest)
    return manifest


def _append(out: Path, manifest: dict, rows: list[list[str]], failure: dict | None) -> dict:
    """Append ``rows`` (the next chunk's) to ``results.csv`` (synced), then record them in the manifest."""
    data = _csv(rows)
    with (out / "results.csv").open("ab") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    manifest = {**manifest, "chunks_done": manifest["chunks_done"] + 1,
                "results_bytes": manifest["results_bytes"] + len(data),
                "failed_chunks": manifest["failed_chunks"] + ([failure] if failure else [])}
    _write_json(out / "sweep.json", manifest)
    return manifest


@contextlib.contextmanager
def _outcomes(sweep: Sweep, chunks: range, size: int, backend: str, scheduler):
    """The chunks' outcomes as they finish: in this process, or on the Dask cluster of ``scheduler``
    (closed, so its tasks are cancelled, before a cluster started for the run is)."""
    if scheduler is None:
        with contextlib.closing(_in_process(sweep, chunks, size, backend)) as outcomes:
            yield outcomes
        return
    from . import sweep_dask
    with contextlib.ExitStack() as stack:
        client = scheduler
        if isinstance(scheduler, str):
            client = stack.enter_context(sweep_dask.connect(scheduler))
        outcomes = sweep_dask.chunk_outcomes(client, sweep, chunks, size, backend)
        yield stack.enter_context(contextlib.closing(outcomes))


def run_sweep(sweep: Sweep, out: str | Path, *, chunk_size: int | None = None, backend: str | None = None,
              progress: Callable[[int, int], None] | None = None, scheduler=None,
              formats: tuple[str, ...] = ()) -> SweepReport:
    """Run ``sweep`` into the directory ``out`` (module docstring), resuming a run found there.

    ``chunk_size`` (cases per chunk, default :data:`DEFAULT_CHUNK_SIZE` here and
    :data:`DEFAULT_TASK_CHUNK_SIZE` with a ``scheduler``) and ``backend`` (``"numpy"``
    or ``"jax"``, default ``"numpy"``) default to those of the run being resumed.  ``progress(done,
    total)`` is called with the number of cases done, at the start and as each chunk finishes.
    ``scheduler``: None (run here), ``"local:N"`` (a Dask ``LocalCluster`` of N worker processes for the
    run), a Dask scheduler's address, or a ``distributed.Client``.  ``formats``: names of
    :data:`sailsim.analysis.sweep_formats.FORMATS` also written once every chunk is done.
    """
    from . import sweep_formats
    if chunk_size is not None and chunk_size < 1:
        raise ValueError(f"chunk_size = {chunk_size!r}: expected an integer >= 1")
    if backend is not None and backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    for name in formats:
        sweep_formats.check(sweep, name)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with _locked(out):
        manifest = _start(sweep, out, chunk_size, backend, scheduler is not None)
        size, total = manifest["chunk_size"], len(sweep)
        chunks = math.ceil(total / size)
        skipped = manifest["chunks_done"]
        done = min(skipped * size, total)
        single: Counter = Counter()
        failed = 0
        finished: dict[int, ChunkRows | ChunkFailure] = {}
        if progress:
            progress(done, total)
        with _outcomes(sweep, range(skipped, chunks), size, manifest["backend"], scheduler) as outcomes:
            for chunk, outcome in outcomes:
                finished[chunk] = outcome
                done += len(chunk_cases(chunk, size, total))
                while manifest["chunks_done"] in finished:  # written in chunk order
                    next_chunk = manifest["chunks_done"]
                    outcome = finished.pop(next_chunk)
                    indices = chunk_cases(next_chunk, size, total)
                    if isinstance(outcome, ChunkFailure):
                        failure = {"chunk": next_chunk, "cases": [indices.start, indices.stop - 1],
                                   "reason": outcome.reason}
                        manifest = _append(out, manifest, _failed_rows(sweep, indices), failure)
                    else:
                        single.update(outcome.single)
                        failed += sum(row[-1] == "0" for row in outcome.rows)
                        manifest = _append(out, manifest, outcome.rows, None)
                if progress:
                    progress(done, total)
        for name in formats:
            sweep_formats.write(sweep, out, name)
    run_now = total - min(skipped * size, total)
    failed_chunks = manifest["failed_chunks"]
    lost = sum(f["cases"][1] - f["cases"][0] + 1 for f in failed_chunks if f["chunk"] >= skipped)
    return SweepReport(cases=total, chunks=chunks, skipped=skipped,
                       batched=run_now - sum(single.values()) - lost, single=dict(single), failed=failed,
                       failed_chunks=tuple(failed_chunks))

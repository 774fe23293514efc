"""Hostile-input campaign (issue 16): every field of every example file mutated, and physically extreme
runs, each through the real command in a subprocess with a timeout, each outcome classified.

Run: ``python benchmarks/hostile_campaign.py`` (about half an hour on 2 shared cores; ``--help`` for
subsets).  Exits 1 if any case is a defect, else 0.

What is mutated (``examples/``):

- scenario files (``beam_reach``, ``gusty_course``, ``step_response``, ``triangle``, ``upwind_beat``):
  run with ``sailsim simulate FILE --out DIR``;
- boat files (``default_boat``, ``stall_boat``): run through a harness scenario of this script,
  ``[boat] file = "NAME"`` on the 6-DOF model (the model that reads every boat field), 5 s of a reach;
- the sweep file (``sweep.toml``): run with ``sailsim sweep FILE --out DIR`` (its base scenario as below);
- the foil table ``naca0015.csv``: no example names it, so a harness boat (``base = "default"``, rudder
  and keel ``model = "table"``, ``table = "naca0015.csv"``) in the harness scenario reads it;
- ``step_response.toml`` as ``sailsim simulate`` writes it back, every default written out and the boat
  inline (``resolved_step_response.toml``), so that every field a scenario can hold is attacked, with the
  numeric mutations only (400-digit integer, ``1e308``, ``0``, negative, ``inf``).

The sweep file gets its optional ``dt = 0.05`` written out, to be mutated too.  Mutations of a TOML
file (the file is parsed, changed and written back without its comments): each
numeric leaf set to ``nan``, ``inf``, ``-inf``, its negative (-1 for zero), ``0``, ``1e308``, a 400-digit
integer written out in full, a string, an array and a table; each string leaf set to a number, an unknown
word, ``""``, an array and a table; each array replaced by ``[]``, a longer array, a number, a string and a
table, and its elements (all of a short array, the first and last of a long one) mutated as leaves;
each field and each table deleted; an unknown key added to each table (the root too); and damaged
syntax: the text cut in the middle, the first table header's bracket unbalanced, an array's closing
bracket dropped, a string left open, a key given twice, bytes that are no UTF-8, an empty file.  Of the
CSV table: cells of its first, middle and last rows set to the numeric mutations, a word and nothing;
rows and the header deleted, a column dropped or added, a row given an extra value, a row repeated,
the file cut in the middle or empty.

Runs kept short: every mutated scenario, and every scenario a mutated file runs in (the sweep's base,
the harness), has its ``t_final`` capped at ``--cap`` seconds (20 by default; the harness: 5 s),
except when the mutation is on ``t_final`` or ``output_dt`` itself: then the file's own ``t_final``
stays, since the pair is what is under attack.  The physically extreme runs keep their own durations
(from ``--cap`` too, unless the duration is the point).  ``SAILSIM_ENGINE=numpy`` in each run (the JAX
engine would compile once per process, for seconds); ``--engine auto`` runs the default instead.

Classes, from the exit status, stderr and what is on disk:

- ``error``: exit 2, exactly one line on stderr (``sailsim: error: ...``), no traceback;
- ``stopped``: exit 1, exactly one line on stderr, and the rows kept on disk (``trajectory.csv`` with at
  least one row; a sweep's ``results.csv``);
- ``accepted``: exit 0, nothing on stderr, and only finite numbers in the trajectory (a sweep: in the
  speeds of its successful cases);
- a defect otherwise: ``traceback``, ``hang`` (past ``--timeout``), ``exit N`` (any other status),
  ``lines`` (more than one line on stderr, or any on exit 0), ``rows lost`` (exit 1 with no rows on disk),
  ``non-finite`` (exit 0 with a non-finite number in the trajectory), ``no output`` (exit 0 without it).

It prints the counts per class and per mutation kind, each defect (file, field, mutation, the stderr
line that says most), the load average before and after and the wall time.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import copy
import csv
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SCENARIOS = (
    "beam_reach.toml",
    "gusty_course.toml",
    "step_response.toml",
    "triangle.toml",
    "upwind_beat.toml",
)
BOATS = ("default_boat.toml", "stall_boat.toml")
SWEEPS = ("sweep.toml",)
TABLES = ("naca0015.csv",)
#: ``step_response.toml`` as ``sailsim simulate`` writes it back (every default written out, the boat inline),
#: so that every field of a scenario and a boat is attacked; only by the kinds of RESOLVED_KINDS.
RESOLVED = "resolved_step_response.toml"
RESOLVED_KINDS = ("int400", "1e308", "zero", "negative", "inf")
HARNESS = "hostile_harness.toml"
TABLE_BOAT = "hostile_table_boat.toml"
HARNESS_T_FINAL = 5.0
#: A 400-digit integer, written out in full (beyond a float's range, ~1.8e308).
HUGE_INT = 10**399
NUMERIC = {
    "nan": math.nan,
    "inf": math.inf,
    "-inf": -math.inf,
    "negative": None,
    "zero": 0,
    "1e308": 1e308,
    "int400": HUGE_INT,
    "string": "abc",
    "list": [1.0, 2.0],
    "table": {"x": 1.0},
}
WORDS = {"number": 1.0, "bad_string": "no-such-value", "empty_string": "", "list": ["a"], "table": {"x": 1.0}}
ARRAYS = {"empty_array": [], "longer_array": None, "scalar": 1.0, "string": "abc", "table": {"x": 1.0}}
CLASSES = ("error", "stopped", "accepted")


@dataclass
class Case:
    """One run: ``files`` (name -> text or bytes) written into a fresh directory over the examples (capped),
    then ``command`` run on ``target`` there."""

    file: str
    field: str
    mutation: str
    command: str
    target: str
    files: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"{self.file}:{self.field}:{self.mutation}"


# ---------------------------------------------------------------------------------------------- TOML text


def _key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else '"' + key.replace('"', '\\"') + '"'


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else ("inf" if value > 0 else "-inf")
            if math.isinf(value)
            else repr(value)
        )
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(map(_value, value)) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def _is_table_array(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def toml_text(table: dict, prefix: tuple[str, ...] = ()) -> str:
    """``table`` as TOML: its plain keys, then sub-tables as ``[a.b]`` and arrays of tables as ``[[a]]``."""
    lines = [
        f"{_key(k)} = {_value(v)}"
        for k, v in table.items()
        if not isinstance(v, dict) and not _is_table_array(v)
    ]
    for k, v in table.items():
        path = ".".join(map(_key, (*prefix, k)))
        if isinstance(v, dict):
            lines += ["", f"[{path}]", toml_text(v, (*prefix, k))]
        elif _is_table_array(v):
            for item in v:
                lines += ["", f"[[{path}]]", toml_text(item, (*prefix, k))]
    return "\n".join(lines).strip("\n") + "\n"


# ---------------------------------------------------------------------------------------------- mutations


Path_ = tuple  # a path into a parsed TOML document: keys and list indices


def _dotted(path: Path_) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text


def _get(doc, path: Path_):
    for part in path:
        doc = doc[part]
    return doc


def _set(doc, path: Path_, value):
    doc = copy.deepcopy(doc)
    _get(doc, path[:-1])[path[-1]] = value
    return doc


def _delete(doc, path: Path_):
    doc = copy.deepcopy(doc)
    del _get(doc, path[:-1])[path[-1]]
    return doc


def _numeric_mutations(value) -> Iterator[tuple[str, object]]:
    for kind, new in NUMERIC.items():
        if kind == "negative":
            new = -abs(value) if value != 0 else -1
        yield kind, new


def _leaf_mutations(value) -> Iterator[tuple[str, object]]:
    """``(kind, new value)`` for a leaf (a number, a string, a boolean) of a TOML document."""
    if isinstance(value, bool):
        yield from (("number", 1.0), ("string", "yes"), ("list", [True]))
    elif isinstance(value, (int, float)):
        yield from _numeric_mutations(value)
    elif isinstance(value, str):
        yield from WORDS.items()


def _array_elements(value: list) -> list[int]:
    return list(range(len(value))) if len(value) <= 3 else [0, len(value) - 1]


def document_mutations(doc: dict) -> Iterator[tuple[Path_, str, dict]]:
    """``(path, kind, mutated document)`` for each leaf, array, table and key of ``doc`` (see the module)."""

    def walk(node, path: Path_):
        if isinstance(node, dict):
            yield path, "unknown_key", _set(doc, (*path, "no_such_key"), 1.0)
            for key, value in node.items():
                child = (*path, key)
                yield child, "delete_table" if isinstance(value, dict) else "delete", _delete(doc, child)
                yield from walk(value, child)
        elif _is_table_array(node):
            for i, item in enumerate(node):
                yield (*path, i), "delete_table", _delete(doc, (*path, i))
                yield from walk(item, (*path, i))
        elif isinstance(node, list):
            for kind, new in ARRAYS.items():
                if kind == "longer_array":
                    new = node + node[-1:] if node else [1.0]
                yield path, kind, _set(doc, path, new)
            for i in _array_elements(node):
                yield from walk(node[i], (*path, i))
        else:
            for kind, new in _leaf_mutations(node):
                yield path, kind, _set(doc, path, new)

    yield from walk(doc, ())


def syntax_damages(text: str) -> Iterator[tuple[str, str | bytes]]:
    """``(kind, damaged text)`` of a TOML text."""
    lines = text.splitlines()
    yield "truncated", text[: len(text) // 2]
    yield "empty_file", ""
    yield "not_utf8", b"\xff\xfe" + text.encode()[:40]

    def first(pattern: str) -> int | None:
        return next((i for i, line in enumerate(lines) if re.search(pattern, line)), None)

    for kind, pattern, change in (
        ("unbalanced_bracket", r"^\[", lambda line: line.rstrip().rstrip("]")),
        ("open_array", r"= \[.*\]$", lambda line: line[: line.rindex("]")]),
        ("open_string", r'= ".*"$', lambda line: line[:-1]),
    ):
        i = first(pattern)
        if i is not None:
            yield kind, "\n".join(lines[:i] + [change(lines[i])] + lines[i + 1 :]) + "\n"
    i = first(r"^\w+ = ")
    if i is not None:
        yield "duplicate_key", text + lines[i] + "\n"


def csv_mutations(text: str) -> Iterator[tuple[str, str, str]]:
    """``(field, kind, mutated text)`` of a CSV table: cells of its first, middle and last rows, then
    whole-file damage."""
    lines = text.splitlines()
    data = [i for i, line in enumerate(lines) if line and not line.startswith("#")]
    header, rows = data[0], data[1:]
    columns = lines[header].split(",")

    def replaced(i: int, line: str | None) -> str:
        return "\n".join(lines[:i] + ([] if line is None else [line]) + lines[i + 1 :]) + "\n"

    for i in (rows[0], rows[len(rows) // 2], rows[-1]):
        cells = lines[i].split(",")
        for c, column in enumerate(columns):
            number = float(cells[c])
            kinds = [(k, v) for k, v in _numeric_mutations(number) if k not in ("list", "table")]
            for kind, new in [*kinds, ("empty_cell", "")]:
                cell = _value(new) if not isinstance(new, str) else new
                yield (
                    f"line {i + 1}.{column}",
                    kind,
                    replaced(i, ",".join(cells[:c] + [cell] + cells[c + 1 :])),
                )
        yield f"line {i + 1}", "delete_row", replaced(i, None)
        yield f"line {i + 1}", "extra_value", replaced(i, lines[i] + ",1.0")
    yield "header", "delete_header", replaced(header, None)
    yield (
        "header",
        "unknown_column",
        "\n".join(
            line + (",cm" if i == header else ",0.0" if i in rows else "") for i, line in enumerate(lines)
        )
        + "\n",
    )
    yield (
        "cd",
        "delete_column",
        "\n".join(line.rsplit(",", 1)[0] if i >= header else line for i, line in enumerate(lines)) + "\n",
    )
    yield f"line {rows[1] + 1}", "repeated_row", replaced(rows[1], lines[rows[1]] + "\n" + lines[rows[1]])
    yield "file", "header_only", "\n".join(lines[: header + 1]) + "\n"
    yield "file", "truncated", text[: len(text) // 2]
    yield "file", "empty_file", ""


# ---------------------------------------------------------------------------------------------- the cases


def _capped(doc: dict, cap: float) -> dict:
    return {**doc, "t_final": min(doc.get("t_final", 100.0), cap)}


def harness_files(boat_file: str) -> dict[str, str]:
    """The harness scenario (6-DOF, a 5 s reach) sailing the boat file ``boat_file``, and the table boat."""
    harness = {
        "model": "6dof",
        "t_final": HARNESS_T_FINAL,
        "output_dt": 0.5,
        "boat": {"file": boat_file},
        "wind": {"speed": 5.0},
        "initial": {"psi": 1.5707963267948966, "u": 1.0},
        "control": {"mode": "open_loop", "delta_s": -0.8, "delta_r": 0.025},
    }
    table_boat = {
        "name": "tables",
        "base": "default",
        "rudder": {"model": "table", "table": "naca0015.csv"},
        "keel": {"model": "table", "table": "naca0015.csv"},
    }
    return {HARNESS: toml_text(harness), TABLE_BOAT: toml_text(table_boat)}


def _duration_field(path: Path_) -> bool:
    return bool(path) and path[0] in ("t_final", "output_dt")


def _example(name: str) -> dict:
    """The parsed example file ``name``, or :data:`RESOLVED`, made by sailsim from ``step_response.toml``."""
    if name != RESOLVED:
        return tomllib.loads((EXAMPLES / name).read_text())
    sys.path.insert(0, str(ROOT / "src"))
    from sailsim.io import load_scenario, scenario_to_toml

    return tomllib.loads(scenario_to_toml(load_scenario(EXAMPLES / "step_response.toml")))


def base_files(cap: float) -> dict[str, str]:
    """The examples every case starts from, each scenario's ``t_final`` capped at ``cap``."""
    files = {name: toml_text(_capped(_example(name), cap)) for name in (*SCENARIOS, RESOLVED)}
    for name in (*BOATS, *SWEEPS, *TABLES):
        files[name] = (EXAMPLES / name).read_text()
    return files


def file_cases(cap: float, files: set[str] | None = None) -> Iterator[Case]:
    """Every mutation of every example file (module docstring), as cases."""
    for name in (*SCENARIOS, RESOLVED, *BOATS, *SWEEPS):
        if files and name not in files:
            continue
        doc = _example(name)
        if name in SWEEPS:
            doc = {"dt": 0.05, **doc}  # its one optional key, written out to be mutated too
        command = "sweep" if name in SWEEPS else "simulate"
        scenario = name in SCENARIOS or name == RESOLVED
        target = name if scenario or name in SWEEPS else HARNESS
        extra = harness_files(name) if name in BOATS else {}
        yield Case(name, "", "unchanged", command, target, {**extra})
        for path, kind, mutated in document_mutations(doc):
            if name == RESOLVED and kind not in RESOLVED_KINDS:
                continue
            if scenario and not _duration_field(path):
                mutated = _capped(mutated, cap)
            yield Case(name, _dotted(path), kind, command, target, {**extra, name: toml_text(mutated)})
        text = toml_text(_capped(doc, cap) if scenario else doc)
        for kind, damaged in syntax_damages(text) if name != RESOLVED else ():
            yield Case(name, "", kind, command, target, {**extra, name: damaged})
    for name in TABLES:
        if files and name not in files:
            continue
        extra = harness_files(TABLE_BOAT)
        yield Case(name, "", "unchanged", "simulate", HARNESS, dict(extra))
        for where, kind, mutated in csv_mutations((EXAMPLES / name).read_text()):
            yield Case(name, where, kind, "simulate", HARNESS, {**extra, name: mutated})


def _merge(doc: dict, changes: dict) -> dict:
    out = copy.deepcopy(doc)
    for key, value in changes.items():
        out[key] = _merge(out.get(key, {}), value) if isinstance(value, dict) else value
    return out


def _scaled_hull(factor: float) -> dict:
    """The default boat's masses and inertias times ``factor`` (kg, kg m^2)."""
    hull = {"m": 15.3, "m11": 17.1, "m22": 26.4, "J33": 2.5, "J11": 2.04}
    return {key: value * factor for key, value in hull.items()}


def extreme_cases(cap: float) -> Iterator[Case]:
    """Physically extreme runs, each an example with some fields changed (the field says which)."""
    reach = {
        "t_final": cap,
        "boat": {"preset": "default"},
        "wind": {"speed": 5.0},
        "initial": {"psi": 1.5707963267948966, "u": 1.0},
        "control": {"delta_s": -0.8, "delta_r": 0.025},
    }
    step = _capped(tomllib.loads((EXAMPLES / "step_response.toml").read_text()), cap)
    beat = _capped(tomllib.loads((EXAMPLES / "upwind_beat.toml").read_text()), cap)
    gains = {"k1": 1e6, "k2": 1e6, "k3": 1e6, "k4": 1e6}
    runs: list[tuple[str, dict, dict]] = [
        ("solver.max_step = 1e-300", reach, {"solver": {"max_step": 1e-300}}),
        ("solver.max_step = 1e-300, LSODA", reach, {"solver": {"max_step": 1e-300, "method": "LSODA"}}),
        ("0.01 kg boat", reach, {"boat": {"hull": _scaled_hull(0.01 / 15.3)}}),
        (
            "0.01 kg boat, LSODA",
            reach,
            {"boat": {"hull": _scaled_hull(0.01 / 15.3)}, "solver": {"method": "LSODA"}},
        ),
        ("1e12 kg boat", reach, {"boat": {"hull": _scaled_hull(1e12 / 15.3)}}),
        ("environment.g = 1e6", reach, {"environment": {"g": 1e6}}),
        ("environment.g = 1e6, 4dof", reach, {"model": "4dof", "environment": {"g": 1e6}}),
        ("environment.g = 1e6, 6dof", reach, {"model": "6dof", "environment": {"g": 1e6}}),
        ("gains k1..k4 = 1e6", step, {"control": gains}),
        ("gains k1..k4 = 1e6, sampled 10 Hz", step, {"control": {**gains, "sampling": 10.0}}),
        ("gains k1..k4 = 1e6, mission", beat, {"control": {"mode": "heading", **gains}}),
        *[
            (f"wind {s} m/s, 4dof", reach, {"model": "4dof", "wind": {"speed": float(s)}})
            for s in (30, 40, 50, 60)
        ],
        *[(f"wind {s} m/s, 6dof", reach, {"model": "6dof", "wind": {"speed": float(s)}}) for s in (30, 60)],
        ("wind 60 m/s, 3dof", reach, {"wind": {"speed": 60.0}}),
        ("wind 1e6 m/s", reach, {"wind": {"speed": 1e6}}),
        ("wind 1e300 m/s", reach, {"wind": {"speed": 1e300}}),
        ("initial heel 90 deg, 4dof", reach, {"model": "4dof", "initial": {"phi": math.pi / 2}}),
        ("initial heel 90 deg, 6dof", reach, {"model": "6dof", "initial": {"phi": math.pi / 2}}),
        ("initial heel 180 deg, 4dof", reach, {"model": "4dof", "initial": {"phi": math.pi}}),
        ("initial pitch 90 deg, 6dof", reach, {"model": "6dof", "initial": {"theta": math.pi / 2}}),
        ("initial heave 100 m, 6dof", reach, {"model": "6dof", "initial": {"z": 100.0}}),
        ("initial u = 1e3 m/s", reach, {"initial": {"u": 1e3}}),
        ("initial u = -1e3 m/s", reach, {"initial": {"u": -1e3}}),
        ("initial r = 1e3 rad/s", reach, {"initial": {"r": 1e3}}),
        ("initial x = 1e300 m", reach, {"initial": {"x": 1e300}}),
        ("initial psi = 1e300 rad", reach, {"initial": {"psi": 1e300}}),
        ("J33 = 1e-9", reach, {"boat": {"hull": {"J33": 1e-9}}}),
        ("l_phi = 1e-9, 4dof", reach, {"model": "4dof", "boat": {"hull": {"l_phi": 1e-9}}}),
        ("sail area 1e4 m^2", reach, {"boat": {"sail": {"area": 1e4}}}),
        ("resistance 1e9", reach, {"boat": {"hull": {"resistance_quadratic": [1e9, 1e9, 1e9]}}}),
        ("rtol = atol = 1e-300", reach, {"solver": {"rtol": 1e-300, "atol": 1e-300}}),
        ("rtol = 1e300", reach, {"solver": {"rtol": 1e300}}),
        ("BDF", step, {"solver": {"method": "BDF"}}),
        ("Radau", step, {"solver": {"method": "Radau"}}),
        (
            "servo time constants 1e-9",
            reach,
            {"actuators": {"kind": "servo", "sail_time_constant": 1e-9, "rudder_time_constant": 1e-9}},
        ),
        ("servo rate 1e-9 rad/s", reach, {"actuators": {"kind": "servo", "sail_rate_max": 1e-9}}),
        ("sampling 1e9 Hz", step, {"control": {"sampling": 1e9}}),
        ("sampling 1e-9 Hz", step, {"control": {"sampling": 1e-9}}),
        ("sensors rate 1e9 Hz", step, {"sensors": {"rate": 1e9}}),
        (
            "sensors noise 1e6",
            step,
            {"sensors": {"heading_std": 1e6, "speed_std": 1e6, "wind_speed_std": 1e6}},
        ),
        ("mission rate 1e9 Hz", beat, {"mission": {"rate": 1e9}}),
        ("mission mark 1e300 m away", beat, {"mission": {"waypoints": [[1e300, 0.0]]}}),
        ("mission radius 1e300 m", beat, {"mission": {"radius": 1e300}}),
        ("mission 10000 marks", beat, {"mission": {"waypoints": [[float(i), 0.0] for i in range(10000)]}}),
        ("gusty grid_dt 1e-6 s", reach, {"wind": {"model": "gusty", "speed": 5.0, "grid_dt": 1e-6}}),
        (
            "gusty grid_dt 1e-6 s, t_final 1e4",
            reach,
            {"t_final": 1e4, "output_dt": 100.0, "wind": {"model": "gusty", "speed": 5.0, "grid_dt": 1e-6}},
        ),
        ("gusty gust_std 1e6", reach, {"wind": {"model": "gusty", "speed": 5.0, "gust_std": 1e6}}),
        (
            "gusty time constants 1e-9",
            reach,
            {
                "wind": {
                    "model": "gusty",
                    "speed": 5.0,
                    "gust_time_constant": 1e-9,
                    "shift_time_constant": 1e-9,
                }
            },
        ),
        (
            "tidal period 1e-9 s",
            reach,
            {"current": {"model": "tidal", "amplitude": [1.0, 0.0], "period": 1e-9}},
        ),
        ("current 1e3 m/s", reach, {"current": {"velocity": [1e3, 0.0]}}),
        (
            "schedule 1e5 times",
            reach,
            {
                "wind": {
                    "model": "schedule",
                    "speed": 5.0,
                    "times": [float(i + 1) for i in range(100000)],
                    "speeds": [5.0] * 100000,
                    "directions": [0.0] * 100000,
                }
            },
        ),
        ("t_final 1e9, output_dt 1e-9", reach, {"t_final": 1e9, "output_dt": 1e-9}),
        ("t_final 1e6", reach, {"t_final": 1e6, "output_dt": 1000.0}),
        ("t_final 1e-300", reach, {"t_final": 1e-300, "output_dt": 1e-300}),
        ("output_dt 1e-6", reach, {"output_dt": 1e-6}),
    ]
    for label, base, changes in runs:
        yield Case(
            "extreme",
            label,
            "extreme",
            "simulate",
            "extreme.toml",
            {"extreme.toml": toml_text(_merge(base, changes))},
        )
    sweep = tomllib.loads((EXAMPLES / "sweep.toml").read_text())
    sweeps = [
        ("sweep dt 1e-9", {"dt": 1e-9}),
        ("sweep dt 1e308", {"dt": 1e308}),
        ("sweep dt 50 (> t_final)", {"dt": 50.0}),
        ("sweep num 2e6", {"axis": [{"field": "wind.speed", "start": 1.0, "stop": 9.0, "num": 2 * 10**6}]}),
        ("sweep num 1e18", {"axis": [{"field": "wind.speed", "start": 1.0, "stop": 9.0, "num": 10**18}]}),
        ("sweep over t_final 1e-3", {"axis": [{"field": "t_final", "values": [1e-3, 0.01]}]}),
        ("sweep over model", {"axis": [{"field": "model", "values": ["3dof", "4dof", "6dof"]}]}),
        ("sweep over boat.preset", {"axis": [{"field": "boat.preset", "values": ["default", "nope"]}]}),
        ("sweep over a table", {"axis": [{"field": "wind", "values": [1.0]}]}),
        ("sweep over solver.max_step 1e-300", {"axis": [{"field": "solver.max_step", "values": [1e-300]}]}),
        (
            "sweep over wind 60 m/s, 4dof",
            {"axis": [{"field": "model", "values": ["4dof"]}, {"field": "wind.speed", "values": [60.0]}]},
        ),
    ]
    for label, changes in sweeps:
        yield Case(
            "extreme",
            label,
            "extreme",
            "sweep",
            "sweep.toml",
            {"sweep.toml": toml_text({**sweep, **changes})},
        )


# ---------------------------------------------------------------------------------------------- running


@dataclass
class Outcome:
    case: Case
    kind: str  # a class of CLASSES, or the defect's name
    line: str  # the stderr line that says most (the exception's, for a traceback)
    seconds: float


def _rows(path: Path) -> list[list[str]] | None:
    if not path.is_file():
        return None
    with path.open(newline="") as handle:
        return list(csv.reader(handle))


def _finite(cell: str) -> bool:
    try:
        return math.isfinite(float(cell))
    except ValueError:
        return True  # words (a sweep's swept strings) are no numbers


def classify(rc: int | None, stderr: str, command: str, out: Path) -> tuple[str, str]:
    """``(class or defect, the line that says most)`` of a finished run (``rc`` None: timed out)."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    line = (
        next((x for x in reversed(lines) if not x.startswith(" ")), "")
        if "Traceback" in stderr
        else (lines[0] if lines else "")
    )
    if rc is None:
        return "hang", line
    if "Traceback (most recent call last)" in stderr:
        return "traceback", line
    if rc not in (0, 1, 2):
        return f"exit {rc}", line
    if (rc != 0 and len(lines) != 1) or (rc == 0 and lines):
        return "lines", " | ".join(lines)[:300]
    if rc == 2:
        return ("error", line) if line.startswith("sailsim: error: ") else ("lines", line)
    rows = _rows(out / ("results.csv" if command == "sweep" else "trajectory.csv"))
    if rc == 1:
        return ("stopped", line) if rows and len(rows) >= 2 - (command == "sweep") else ("rows lost", line)
    if not rows or len(rows) < 2:
        return "no output", ""
    header, body = rows[0], rows[1:]
    if command == "sweep":
        checked = [header.index(c) for c in ("final_speed", "mean_speed")]
        bad = [row for row in body if row[-1] == "1" and not all(_finite(row[c]) for c in checked)]
    else:
        bad = [row for row in body if not all(map(_finite, row))]
    if bad:
        return "non-finite", ",".join(bad[0])[:200]
    return "accepted", ""


def write_case(case: Case, base: dict[str, str], workdir: Path) -> None:
    """The files of ``case`` in ``workdir``: ``base`` (the capped examples), its own over them."""
    for name, text in {**base, **case.files}.items():
        target = workdir / name
        target.write_bytes(text) if isinstance(text, bytes) else target.write_text(text)


def run_case(case: Case, base: dict[str, str], timeout: float, engine: str, keep: Path | None) -> Outcome:
    """Write the case's files into a fresh directory, run its command there, classify what it did."""
    workdir = Path(tempfile.mkdtemp(prefix="hostile_"))
    outcome = None
    try:
        write_case(case, base, workdir)
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
        if engine == "numpy":
            env["SAILSIM_ENGINE"] = "numpy"
        argv = [sys.executable, "-m", "sailsim", case.command, case.target, "--out", "out"]
        start = time.perf_counter()
        try:
            done = subprocess.run(
                argv,
                cwd=workdir,
                env=env,
                capture_output=True,
                text=True,
                timeout=timeout,
                stdin=subprocess.DEVNULL,
            )
            rc, stderr = done.returncode, done.stderr
        except subprocess.TimeoutExpired as expired:
            rc, stderr = None, (expired.stderr or b"").decode(errors="replace")
        seconds = time.perf_counter() - start
        outcome = Outcome(case, *classify(rc, stderr, case.command, workdir / "out"), seconds)
        return outcome
    finally:
        if keep is not None and (outcome is None or is_defect(outcome.kind)):
            shutil.copytree(workdir, keep / re.sub(r"[^\w.-]+", "_", case.name)[:150], dirs_exist_ok=True)
        shutil.rmtree(workdir, ignore_errors=True)


def is_defect(kind: str) -> bool:
    return kind not in CLASSES


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--jobs", type=int, default=2, help="runs in parallel (default 2)")
    parser.add_argument(
        "--timeout", type=float, default=120.0, help="seconds before a run is a hang (default 120)"
    )
    parser.add_argument(
        "--cap", type=float, default=20.0, help="t_final cap of the mutated scenarios, s (20)"
    )
    parser.add_argument("--files", default="", help="comma-separated example files to mutate (default: all)")
    parser.add_argument("--kinds", default="", help="comma-separated mutation kinds (default: all)")
    parser.add_argument("--match", default="", help="only cases whose name FILE:FIELD:KIND contains this")
    parser.add_argument("--every", type=int, default=1, help="run every N-th case only")
    parser.add_argument("--no-extreme", action="store_true", help="leave out the physically extreme runs")
    parser.add_argument("--extreme-only", action="store_true", help="only the physically extreme runs")
    parser.add_argument("--engine", choices=("numpy", "auto"), default="numpy", help="SAILSIM_ENGINE (numpy)")
    parser.add_argument("--keep", type=Path, default=None, help="copy each defect's directory here")
    parser.add_argument(
        "--list", default="", help="also list the cases of these classes (e.g. accepted,stopped)"
    )
    args = parser.parse_args(argv)
    files = set(filter(None, args.files.split(",")))
    kinds = set(filter(None, args.kinds.split(",")))
    cases = [] if args.extreme_only else list(file_cases(args.cap, files or None))
    if not args.no_extreme and not files:
        cases += list(extreme_cases(args.cap))
    cases = [c for c in cases if (not kinds or c.mutation in kinds) and args.match in c.name][:: args.every]
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
    base = {**base_files(args.cap), **harness_files("default_boat.toml")}
    print(
        f"{len(cases)} cases, {args.jobs} jobs, timeout {args.timeout:g} s, t_final cap {args.cap:g} s; "
        f"{os.cpu_count()} CPUs, load average {_load()}",
        flush=True,
    )
    start = time.perf_counter()
    outcomes: list[Outcome] = []
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_case, c, base, args.timeout, args.engine, args.keep) for c in cases]
        for k, future in enumerate(concurrent.futures.as_completed(futures), start=1):
            outcomes.append(future.result())
            if k % 100 == 0:
                print(f"  {k} / {len(cases)} done, {time.perf_counter() - start:.0f} s", flush=True)
    wall = time.perf_counter() - start
    order = {c.name: i for i, c in enumerate(cases)}
    outcomes.sort(key=lambda o: order[o.case.name])
    report(outcomes, set(filter(None, args.list.split(","))))
    print(
        f"wall time {wall:.0f} s ({sum(o.seconds for o in outcomes):.0f} s of runs); load average {_load()}"
    )
    return 1 if any(is_defect(o.kind) for o in outcomes) else 0


def report(outcomes: list[Outcome], listed: set[str]) -> None:
    """The counts per class (and defect), per mutation kind, then every defect."""

    def group(o: Outcome) -> str:
        return "extreme" if o.case.file == "extreme" else "file"

    for name in ("file", "extreme"):
        chosen = [o for o in outcomes if group(o) == name]
        if chosen:
            counts = Counter(o.kind for o in chosen)
            text = ", ".join(
                f"{counts[k]} {k}" for k in (*CLASSES, *sorted(set(counts) - set(CLASSES))) if counts[k]
            )
            print(
                f"{'mutated files' if name == 'file' else 'physically extreme'}: {len(chosen)} cases: {text}"
            )
    table: dict[str, Counter] = defaultdict(Counter)
    for o in outcomes:
        table[o.case.mutation][o.kind if o.kind in CLASSES else "defect"] += 1
    print(f"\n{'mutation':<20}{'cases':>7}" + "".join(f"{k:>10}" for k in (*CLASSES, "defect")))
    for mutation, counts in table.items():
        print(
            f"{mutation:<20}{sum(counts.values()):>7}"
            + "".join(f"{counts[k]:>10}" for k in (*CLASSES, "defect"))
        )
    defects = [o for o in outcomes if is_defect(o.kind)]
    print(f"\n{len(defects)} defects" + (":" if defects else ""))
    for o in defects:
        print(f"  [{o.kind}] {o.case.file} | {o.case.field or '-'} | {o.case.mutation} | {o.line}")
    for kind in sorted(listed):
        chosen = [o for o in outcomes if o.kind == kind]
        print(f"\n{len(chosen)} {kind}:")
        for o in chosen:
            print(f"  {o.case.file} | {o.case.field or '-'} | {o.case.mutation} | {o.line}")


if __name__ == "__main__":
    sys.exit(main())

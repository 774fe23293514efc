"""The foils' coefficient models at the file boundary: tables in CSV files, and the checks of each model.

A ``[sail]``, ``[rudder]`` or ``[keel]`` table names its model (``model = "paper"`` by default, so files
without it keep working) and gives that model's keys and no other (:mod:`sailsim.physics.coefficients`):

- ``"paper"``: ``c0``, ``c1`` (model 11);
- ``"stall"``: ``c0``, ``aspect_ratio``, ``cl_max``, optional ``oswald`` (0.9) and ``cd_max`` (2.0),
  with ``cl_max > cd_max / 2`` and ``oswald <= 1``;
- ``"table"``: ``table = "file.csv"``, relative to the file that holds the table, or the table itself as
  ``table_alpha`` (rad), ``table_cl``, ``table_cd`` (what sailsim writes, so that a written scenario stands
  alone).

A CSV table has the columns ``alpha_deg, cl, cd`` (a header row naming them, in any order; lines that
start with ``#`` are comments, where its source belongs), one row per angle of attack in degrees,
increasing (by at least 0.001 deg) from 0 to 180 (extended by symmetry: ``C_L`` odd, ``C_D`` even, so
``C_L`` is 0 at 0 and 180) or from -180 to 180 (the two ends equal), finite numbers, ``|cl| <= 1000`` and
``0 <= cd <= 1000``, and a lift that rises above 0 between 0 and 90 deg and falls below 0 between -90 and
0 deg.  A bad table or key raises the
one-line :class:`sailsim.io.InputError`.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from .params import CHECKS, FoilModel
from .physics.coefficients import MODELS, TABLE_FIELDS
from .physics.coefficients.table import interpolate, lift_extremes

__all__ = ["COLUMNS", "FOILS", "read_table", "resolve_tables", "replaced_models", "check_foils"]

#: The columns of a CSV table.
COLUMNS = ("alpha_deg", "cl", "cd")
#: The boat's foil tables.
FOILS = ("sail", "rudder", "keel")
#: The fields of a coefficient model (all but ``model``), as written in files.
_PARAMETERS = tuple(f.name for f in dataclasses.fields(FoilModel) if f.name != "model")
_TOLERANCE = 1e-9  # on the ends of a table's angles (deg) and on its C_L there (1)
#: The closest angles of a table (deg: finer than any measurement; the lookup keeps a bucket per spacing) and
#: its largest coefficient (a foil's are of order one): the cubics' coefficients stay far from overflow.
_SPACING = 1e-3
_LARGEST = 1e3


def _error(*args, **kwargs):
    from .io import InputError  # sailsim.io imports this module

    return InputError(*args, **kwargs)


def _shown(value) -> str:
    from .io import shown

    return shown(value)


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _full_circle(alpha, cl, cd):
    """The table on -pi to pi (rad): a table from 0 mirrored (``C_L`` odd, ``C_D`` even), the ends exact."""
    if abs(alpha[0]) <= math.radians(_TOLERANCE):
        alpha, cl, cd = (
            np.concatenate([sign * a[:0:-1], a]) for sign, a in ((-1.0, alpha), (-1.0, cl), (1.0, cd))
        )
    alpha = alpha.copy()
    alpha[0], alpha[-1] = -math.pi, math.pi
    return alpha, cl, cd


def _table_problem(alpha, cl, cd, unit: str):
    """The first problem of a table (angles in ``unit``, "deg" or "rad") as ``(column, index, expected)``,
    or None."""
    degrees = [a if unit == "deg" else math.degrees(a) for a in alpha]
    ends = "0 to 180 deg" if unit == "deg" else "0 to pi rad"
    if (
        len(alpha) < 3
        or not (abs(degrees[0]) <= _TOLERANCE or abs(degrees[0] + 180.0) <= _TOLERANCE)
        or abs(degrees[-1] - 180.0) > _TOLERANCE
    ):
        span = f", not {alpha[0]!r} to {alpha[-1]!r}" if alpha else ""
        return (
            "alpha_deg",
            0,
            (
                f"at least 3 angles from {ends} (extended by symmetry) or from -{ends.split(' to ')[1]} "
                f"to {ends.split(' to ')[1]}{span}"
            ),
        )
    for k in range(1, len(alpha)):
        if not degrees[k] - degrees[k - 1] >= _SPACING:
            return "alpha_deg", k, (f"angles strictly increasing ({unit}), by at least {_SPACING:g} deg: the "
                                    f"one before is {alpha[k - 1]!r}")
    for k, value in enumerate(cl):
        if not abs(value) <= _LARGEST:
            return "cl", k, f"a lift coefficient of magnitude at most {_LARGEST:g} (dimensionless)"
    for k, value in enumerate(cd):
        if not 0.0 <= value <= _LARGEST:
            return "cd", k, f"a drag coefficient >= 0, at most {_LARGEST:g} (dimensionless)"
    if abs(degrees[0]) <= _TOLERANCE:
        for k in (0, len(cl) - 1):
            if abs(cl[k]) > _TOLERANCE:
                return "cl", k, "0 at both ends, where a table extended by symmetry (C_L odd) has no lift"
    else:
        for column, values in (("cl", cl), ("cd", cd)):
            if abs(values[0] - values[-1]) > _TOLERANCE:
                return column, len(values) - 1, f"{values[0]!r}, the value at the other end (the same angle)"
    table = _full_circle(np.radians(degrees), np.asarray(cl, dtype=float), np.asarray(cd, dtype=float))
    extremes = lift_extremes(SimpleNamespace(table_alpha=table[0], table_cl=table[1]))
    lift_low, lift_high = interpolate(np.array(extremes), table[0], (table[1],))[0]
    if not lift_high > 0.0 > lift_low:
        return (
            "cl",
            0,
            "a lift that rises above 0 between 0 and 90 deg and falls below 0 between -90 and 0 deg",
        )
    return None


def read_table(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(alpha (rad, -pi to pi), cl, cd)`` of the CSV table at ``path``, checked (module docstring)."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise _error(path, problem=f"cannot read the table: {err}") from None
    rows = [
        (number, row)
        for number, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and not row[0].lstrip().startswith("#")
    ]
    if not rows:
        raise _error(
            path, problem="no header", expected="a header row naming the columns " + ", ".join(COLUMNS)
        )
    header = [name.strip() for name in rows[0][1]]
    if sorted(header) != sorted(COLUMNS):
        raise _error(
            path,
            problem=f"line {rows[0][0]}: header {header}",
            expected="the columns " + ", ".join(COLUMNS) + " (in any order)",
        )
    lines, values = [], {name: [] for name in COLUMNS}
    units = {"alpha_deg": "deg", "cl": "dimensionless", "cd": "dimensionless"}
    for number, row in rows[1:]:
        if len(row) != len(header):
            raise _error(
                path,
                problem=f"line {number}: {len(row)} values",
                expected=f"{len(header)} values, one per column",
            )
        for name, cell in zip(header, row):
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise _error(
                    path,
                    name,
                    cell,
                    problem=f"line {number}, column '{name}' = {_shown(cell.strip())}",
                    expected=f"a finite number ({units[name]})",
                )
            values[name].append(value)
        lines.append(number)
    problem = _table_problem(*(values[name] for name in COLUMNS), "deg")
    if problem:
        column, index, expected = problem
        if not lines:
            raise _error(path, problem="no rows", expected=expected)
        value = values[column][index]
        raise _error(
            path,
            column,
            value,
            problem=f"line {lines[index]}, column '{column}' = {value!r}",
            expected=expected,
        )
    return _full_circle(np.radians(values["alpha_deg"]), np.asarray(values["cl"]), np.asarray(values["cd"]))


def resolve_tables(boat_table, file: str, prefix: str, base_dir) -> dict:
    """The boat's TOML table with each foil's ``table = "file.csv"`` (relative to ``base_dir``) replaced by
    the checked table itself (``table_alpha``, ``table_cl``, ``table_cd``); other values are left to the
    validator.  ``file``, ``prefix`` name things in errors."""
    if not isinstance(boat_table, dict):
        return boat_table
    resolved = dict(boat_table)
    for foil in FOILS:
        table = boat_table.get(foil)
        if not isinstance(table, dict) or "table" not in table:
            continue
        path = _join(prefix, f"{foil}.table")
        name = table["table"]
        inline = [key for key in TABLE_FIELDS if key in table]
        if inline:
            raise _error(
                file,
                path,
                name,
                problem=f"both '{path}' and '{_join(prefix, f'{foil}.{inline[0]}')}'",
                expected="a table file or the table's arrays, not both",
            )
        csv_path = Path(base_dir) / name if isinstance(name, str) else None
        if csv_path is None or not csv_path.is_file():
            raise _error(file, path, name, f"the path of an existing CSV table, relative to {base_dir}")
        alpha, cl, cd = read_table(csv_path)
        resolved[foil] = {key: value for key, value in table.items() if key != "table"} | {
            "table_alpha": alpha.tolist(),
            "table_cl": cl.tolist(),
            "table_cd": cd.tolist(),
        }
    return resolved


def replaced_models(base: dict, override: dict) -> dict:
    """``base`` (a boat's table) without the coefficient keys of each foil whose model ``override`` (a
    partial boat table over it) sets, or whose table it gives: that foil's coefficients are then the
    override's alone (a base's ``c1`` would be no key of a ``"stall"`` model)."""
    stripped = dict(base)
    for foil in FOILS:
        table, own = override.get(foil), base.get(foil)
        if isinstance(table, dict) and isinstance(own, dict) and ({"model", *TABLE_FIELDS} & table.keys()):
            stripped[foil] = {key: value for key, value in own.items() if key not in _PARAMETERS + ("model",)}
    return stripped


def _words(field_name: str) -> str:
    meta = {f.name: f.metadata for f in dataclasses.fields(FoilModel)}[field_name]
    unit = {"1": "dimensionless"}.get(meta["unit"], meta["unit"])
    if field_name in TABLE_FIELDS:
        return f"an array of numbers, each {CHECKS[meta['check']][1]} ({unit})"
    return f"{CHECKS[meta['check']][1]} ({unit})"


def _check_foil(foil, file: str, path: str) -> None:
    if foil.model not in MODELS:
        raise _error(file, _join(path, "model"), foil.model, "one of " + ", ".join(map(repr, MODELS)))
    model = MODELS[foil.model]
    keys = model.REQUIRED + tuple(model.DEFAULTS)
    words = ", ".join(keys).replace(
        ", ".join(TABLE_FIELDS), "table (a CSV file; or table_alpha, table_cl, table_cd)"
    )
    for name in _PARAMETERS:
        value = getattr(foil, name)
        if value is not None and name not in keys:
            raise _error(
                file, _join(path, name), value, f"no {name} with model {foil.model!r} (its keys: {words})"
            )
    for name in model.REQUIRED:
        if getattr(foil, name) is None:
            from .io import MISSING

            raise _error(
                file, _join(path, name), MISSING, f"{_words(name)}, required by model {foil.model!r}"
            )
    if foil.model == "table":
        alpha, cl, cd = foil.table_alpha, foil.table_cl, foil.table_cd
        for name, values in (("table_cl", cl), ("table_cd", cd)):
            if len(values) != len(alpha):
                raise _error(
                    file,
                    _join(path, name),
                    list(values),
                    f"an array of {len(alpha)} numbers, one per angle of {_join(path, 'table_alpha')}",
                )
        problem = _table_problem(list(alpha), cl, cd, "rad")
        if problem:
            column, index, expected = problem
            name = {"alpha_deg": "table_alpha", "cl": "table_cl", "cd": "table_cd"}[column]
            value = getattr(foil, name)[index] if len(alpha) else []
            raise _error(file, f"{_join(path, name)}[{index}]", value, expected)
    for name, value, expected in model.problems(foil):
        raise _error(file, _join(path, name), value, expected)


def check_foils(boat, file: str, prefix: str) -> None:
    """The checks of each foil's coefficient model (see the module docstring); the first failure raises."""
    for name in FOILS:
        _check_foil(getattr(boat, name), file, _join(prefix, name))

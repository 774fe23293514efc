"""The file boundary: boat and scenario TOML files in, validated frozen dataclasses out, and back.

Validation is driven by the field metadata of :mod:`sailsim.params` and :mod:`sailsim.scenario`
(``unit``, ``check``, ``doc``, ``required``), so a field's range and unit are written once.  Every bad
input raises :class:`InputError`, whose one-line message names the file, the dotted field, the value
and what was expected, e.g.::

    boat.toml: field 'hull.m' = -1.0: expected a finite number > 0 (kg)

All values are SI units and radians, as everywhere in sailsim.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import math
import tomllib
import typing
from pathlib import Path
from typing import Any

from .io_foils import check_foils, replaced_models, resolve_tables
from .memory import shortfall
from .params import CHECKS, Boat, Environment, GustyWind, TidalCurrent
from .presets import PRESETS, complete_six_dof
from .scenario import (
    ACTUATOR_KINDS,
    CONTROL_MODES,
    CURRENT_MODELS,
    FORCE_MODES,
    MODELS,
    REPLAY_KINDS,
    SAIL_RULES,
    SAMPLING_MODES,
    SOLVER_ENGINES,
    SOLVER_METHODS,
    WIND_MODELS,
    HeadingControl,
    Mission,
    OpenLoop,
    Replay,
    Scenario,
)

__all__ = [
    "InputError",
    "MISSING",
    "CHOICES",
    "STATE_NAMES",
    "from_table",
    "load_boat",
    "load_scenario",
    "as_scenario",
    "scenario_from_dict",
    "scenario_reader",
    "scenario_to_toml",
    "boat_to_toml",
    "read_toml",
    "write_text",
    "writing",
    "preset_table",
    "write_columns",
    "field_unit",
    "shown",
    "as_real",
]

#: Fields that take one of a fixed set of strings: dotted path (from the scenario's root) -> allowed values.
CHOICES: dict[str, tuple[str, ...]] = {
    "model": MODELS,
    "forces": FORCE_MODES,
    "solver.method": SOLVER_METHODS,
    "solver.engine": SOLVER_ENGINES,
    "actuators.kind": ACTUATOR_KINDS,
    "control.mode": tuple(CONTROL_MODES),
    "wind.model": tuple(WIND_MODELS),
    "current.model": tuple(CURRENT_MODELS),
    "control.sail": SAIL_RULES,
    "control.sampling": SAMPLING_MODES,
    "control.fallback.mode": tuple(mode for mode in CONTROL_MODES if mode != "replay"),
    "control.fallback.sail": SAIL_RULES,
    "control.fallback.sampling": SAMPLING_MODES,
    "boat.preset": tuple(PRESETS),
}

#: State variables of each model, in trajectory-column order (``[initial]`` keys).
STATE_NAMES: dict[str, tuple[str, ...]] = {
    "3dof": ("x", "y", "psi", "u", "v", "r"),
    "4dof": ("x", "y", "psi", "u", "v", "r", "phi", "p"),
    "6dof": ("x", "y", "psi", "u", "v", "r", "z", "phi", "theta", "w", "p", "q"),
}
#: Actuator angles, states of the run when ``[actuators] kind = "servo"``; allowed in ``[initial]`` always.
ACTUATOR_STATES = ("delta_s", "delta_r")
_STATE_UNITS = {
    "x": "m", "y": "m", "z": "m", "psi": "rad", "phi": "rad", "theta": "rad",
    "u": "m/s", "v": "m/s", "w": "m/s", "r": "rad/s", "p": "rad/s", "q": "rad/s",
    "delta_s": "rad", "delta_r": "rad",
}

_BOAT_EXPECTED = ('preset = "NAME" or file = "PATH" (then tables that override some of its values), '
                  'or the whole boat inline (name, [boat.sail], ...)')


class _Missing:
    def __repr__(self) -> str:
        return "missing"


#: The ``value`` of an :class:`InputError` for a required field that is absent.
MISSING = _Missing()


#: The longest value an error message shows whole (characters of its ``repr``).
_SHOWN_LENGTH = 120


def shown(value: Any) -> str:
    """``value`` as an error message shows it: its ``repr``, an integer of more than 20 digits by its leading
    digits and its number of digits (such as a 400-digit one, out of a float's range), and any other
    ``repr`` longer than 120 characters cut, with its length."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**20:
        digits = int(math.log10(abs(value))) + 1
        digits += abs(value) >= 10**digits  # log10 rounds near powers of ten
        digits -= abs(value) < 10 ** (digits - 1)
        lead = str(abs(value) // 10 ** (digits - 6))
        return f"{'-' * (value < 0)}{lead[0]}.{lead[1:]}e+{digits - 1} (an integer of {digits} digits)"
    text = repr(value)
    if len(text) <= _SHOWN_LENGTH:
        return text
    size = f"{len(value)} items" if isinstance(value, (list, tuple, dict)) else f"{len(text)} characters"
    return f"{text[:_SHOWN_LENGTH - 20]}... ({size})"


class InputError(Exception):
    """A bad input: names the file, the dotted field, the value and what was expected.

    Attributes: ``file`` (the path, or ``"<scenario>"`` for a dict), ``field`` (dotted, e.g.
    ``"boat.hull.m"``; ``""`` for the whole file), ``value`` (:data:`MISSING` when absent) and
    ``expected`` (words with the unit, the range or the allowed values).  ``problem`` replaces the
    default ``field 'F' = VALUE`` part of the message (unknown key, missing file, TOML syntax); the message
    shows the value by :func:`shown` (a huge one abbreviated).
    """

    def __init__(
        self, file: Any, field: str = "", value: Any = None, expected: str = "", *, problem: str | None = None
    ):
        self.file, self.field, self.value, self.expected = str(file), field, value, expected
        problem = f"field '{field}' = {shown(value)}" if problem is None else problem
        super().__init__(f"{self.file}: {problem}" + (f": expected {expected}" if expected else ""))


# ---------------------------------------------------------------------------------------------- reading


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _unit_words(unit: str) -> str:
    return {"1": "dimensionless", "SI": "SI units"}.get(unit, unit)


def _number_words(check: str, unit: str) -> str:
    return CHECKS[check][1] + ("" if unit == "-" else f" ({_unit_words(unit)})")


def _table(value: Any, file: str, path: str) -> dict:
    """``value`` if it is a TOML table, else an :class:`InputError` for ``path``."""
    if not isinstance(value, dict):
        raise InputError(file, path, value, f"a table [{path}]")
    return value


def as_real(value: Any) -> float | None:
    """``value`` as a float if it is an int or a float (not a bool) within a float's range, else None (an
    integer such as ``10**400``, which TOML reads whole, is no float)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


def _passes(value: Any, check: str) -> bool:
    """Whether ``value`` is a number within a float's range that passes ``CHECKS[check]``."""
    real = as_real(value)
    return real is not None and CHECKS[check][0](value if isinstance(value, int) else real)


def _number(value: Any, check: str, unit: str, file: str, path: str) -> float:
    """``value`` as a float: an int or float (not a bool) passing ``CHECKS[check]``."""
    if not _passes(value, check):
        raise InputError(file, path, value, _number_words(check, unit))
    return float(value)


def _choice(value: Any, file: str, path: str) -> str:
    """``value`` if it is one of ``CHOICES[path]``."""
    if value not in CHOICES[path]:  # also rejects non-strings
        raise InputError(file, path, value, _expected(str, {}, path))
    return value


def _check_keys(table: dict, allowed: typing.Iterable[str], file: str, prefix: str, suffix: str = "") -> None:
    """An :class:`InputError` for the first key of ``table`` not in ``allowed``."""
    allowed = tuple(allowed)
    for key in table:
        if key not in allowed:
            raise InputError(
                file,
                _join(prefix, key),
                table[key],
                "one of the keys " + ", ".join(allowed) + suffix,
                problem=f"unknown key '{_join(prefix, key)}'",
            )


def _expected(hint: Any, meta: dict, path: str) -> str:
    """What a field of type ``hint`` takes, in words with its unit, range or allowed values."""
    hint = _optional(hint)
    if dataclasses.is_dataclass(hint):
        return f"a table [{path}]"
    if hint is str:
        return "one of " + ", ".join(map(repr, CHOICES[path])) if path in CHOICES else "a string"
    if hint == str | float:  # a choice of strings or a number
        return " or ".join(map(repr, CHOICES[path])) + " or " + _number_words(meta["check"], meta["unit"])
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        count = "" if args[-1] is Ellipsis else f"{len(args)} "
        if typing.get_origin(args[0]) is tuple:  # an array of arrays
            return f"an array of {count}arrays, each " + _expected(args[0], meta, path)[3:]
        return f"an array of {count}numbers, each {_number_words(meta['check'], meta['unit'])}"
    if hint is bool:
        return "true or false"
    if hint is int:
        return "an integer, " + _number_words(meta["check"], meta["unit"])
    return _number_words(meta["check"], meta["unit"])


def _optional(hint: Any) -> Any:
    """``X`` for ``X | None`` (None is a missing key: TOML has no null), else ``hint``."""
    args = typing.get_args(hint)
    if type(None) in args and len(args) == 2 and typing.get_origin(hint) is not None:
        return next(a for a in args if a is not type(None))
    return hint


@functools.cache
def _kind(hint: Any) -> tuple:
    """``(kind, hint)``: how :func:`_value` reads a field of type ``hint`` (``X | None`` as ``X``), worked
    out once per type hint (the ``typing`` introspection is most of a table's reading otherwise)."""
    hint = _optional(hint)
    if dataclasses.is_dataclass(hint):
        return "table", hint
    if hint is str:
        return "string", hint
    if hint == str | float:
        return "choice or number", hint
    if typing.get_origin(hint) is tuple:
        return "tuple", hint
    return {bool: "bool", int: "int", float: "float"}.get(hint, "unknown"), hint


def _value(hint: Any, meta: dict, value: Any, file: str, path: str) -> Any:
    """One field's value, parsed and checked against its type hint and metadata."""
    kind, hint = _kind(hint)
    if kind == "table":
        return from_table(hint, value, file, path)
    if kind == "string":
        if path in CHOICES:
            return _choice(value, file, path)
        if not isinstance(value, str):
            raise InputError(file, path, value, _expected(hint, meta, path))
        return value
    if kind == "choice or number":  # one of CHOICES[path] or a number
        if isinstance(value, str) and value in CHOICES[path]:
            return value
        if not _passes(value, meta["check"]):
            raise InputError(file, path, value, _expected(hint, meta, path))
        return float(value)
    if kind == "tuple":
        args = typing.get_args(hint)
        if not isinstance(value, list) or (args[-1] is not Ellipsis and len(value) != len(args)):
            raise InputError(file, path, value, _expected(hint, meta, path))
        return tuple(_value(args[0], meta, v, file, f"{path}[{i}]") for i, v in enumerate(value))
    if kind == "bool":
        if not isinstance(value, bool):
            raise InputError(file, path, value, _expected(hint, meta, path))
        return value
    if kind == "int":
        if not isinstance(value, int) or not _passes(value, meta["check"]):
            raise InputError(file, path, value, _expected(hint, meta, path))
        return value
    if kind == "float":
        return _number(value, meta["check"], meta["unit"], file, path)
    raise TypeError(f"sailsim.io cannot read a field of type {hint} ({path})")


#: ``typing.get_type_hints`` once per dataclass (it evaluates the string annotations: most of a read's time).
_type_hints = functools.cache(typing.get_type_hints)
#: A dataclass's fields and their names, once per class (a sweep reads thousands of tables).
_fields = functools.cache(dataclasses.fields)
_field_names = functools.cache(lambda cls: tuple(f.name for f in dataclasses.fields(cls)))


def from_table(
    cls: type, table: dict, file: str = "<scenario>", prefix: str = "", given: dict | None = None
) -> Any:
    """An instance of the frozen dataclass ``cls`` from a TOML table, validated by its field metadata.

    ``file`` and ``prefix`` (the dotted path of ``table``, ``""`` at the root) only name things in
    errors.  Nested dataclass fields are sub-tables; ``given`` holds fields the caller has already
    built (they are not read from ``table``).  Absent optional fields take their defaults; unknown
    keys, absent required fields and bad values raise :class:`InputError`.
    """
    table = _table(table, file, prefix)
    fields = _fields(cls)
    _check_keys(table, _field_names(cls), file, prefix)
    hints = _type_hints(cls)
    values = dict(given or {})
    for f in fields:
        if f.name in values:
            continue
        path = _join(prefix, f.name)
        if f.name in table:
            values[f.name] = _value(hints[f.name], f.metadata, table[f.name], file, path)
        elif f.metadata.get("required"):
            raise InputError(file, path, MISSING, _expected(hints[f.name], f.metadata, path))
    return cls(**values)


def read_toml(path: str | Path) -> dict:
    """The parsed TOML file at ``path``; a missing file or bad syntax raises :class:`InputError`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, problem="file does not exist")
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except UnicodeDecodeError as err:
        raise InputError(path, problem=f"invalid TOML: {err}") from None
    except ValueError as err:  # TOMLDecodeError, or an integer of more digits than Python converts
        raise InputError(path, problem=f"invalid TOML: {str(err).split('; use sys.')[0]}") from None


def load_boat(path: str | Path, environment: Environment = Environment()) -> Boat:
    """The boat of a boat file (top-level ``name``; tables [sail] [rudder] [keel] [hull] [limits]
    [six_dof], keys as in :mod:`sailsim.params`), its 6-DOF defaults filled for ``environment``.

    ``base = "default"`` (a preset) or ``base = "other.toml"`` (relative to this file) takes every value
    from that boat, the file overriding only what it sets; a base may have a base (not in a cycle).  A foil's
    table (``table = "file.csv"``) is relative to the file that names it (:mod:`sailsim.io_foils`)."""
    path = Path(path)
    return _boat_of(_based_table(read_toml(path), str(path), path.parent, ()), environment, str(path), "")


def _boat_of(table: dict, environment: Environment, file: str, prefix: str) -> Boat:
    """The boat of a whole boat table (its bases merged in), its foils' models checked, its 6-DOF defaults
    filled."""
    boat = from_table(Boat, table, file, prefix)
    check_foils(boat, file, prefix)
    return complete_six_dof(boat, environment)


def preset_table(name: str) -> dict:
    """The preset boat ``name`` as the table a boat file would hold (derived ``None`` fields left out)."""
    return _as_table(PRESETS[name])


def _merged(base: dict, override: dict) -> dict:
    """``base`` with ``override``'s values in place of its own, sub-tables merged key by key."""
    merged = dict(base)
    for key, value in override.items():
        both = isinstance(value, dict) and isinstance(base.get(key), dict)
        merged[key] = _merged(base[key], value) if both else value
    return merged


def _check_partial(cls: type, table: Any, file: str, prefix: str) -> None:
    """Check the keys and values that a partial table of ``cls`` sets (required fields may be absent)."""
    table = _table(table, file, prefix)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    _check_keys(table, fields, file, prefix)
    hints = _type_hints(cls)
    for key, value in table.items():
        hint, path = _optional(hints[key]), _join(prefix, key)
        if dataclasses.is_dataclass(hint):
            _check_partial(hint, value, file, path)
        else:
            _value(hint, fields[key].metadata, value, file, path)


def _base_table(name: Any, file: str, field: str, base_dir: Path, chain: tuple[Path, ...],
                presets: bool = True) -> dict:
    """The whole table of the base ``name``: a preset (if ``presets``), else a boat file relative to
    ``base_dir``; ``chain``: the files being read that it is a base of (a cycle is an error)."""
    if presets and isinstance(name, str) and name in PRESETS:
        return preset_table(name)
    path = base_dir / name if isinstance(name, str) else None
    if path is None or not path.is_file():
        choices = f"a preset ({', '.join(map(repr, PRESETS))}) or " if presets else ""
        raise InputError(
            file, field, name, f"{choices}the path of an existing boat file, relative to {base_dir}"
        )
    if path.resolve() in chain:
        cycle = " -> ".join(str(p) for p in (*chain, path.resolve()))
        raise InputError(
            file, field, name, problem=f"field '{field}' = {name!r} closes a cycle of boat files: {cycle}"
        )
    return _based_table(read_toml(path), str(path), path.parent, chain)


def _based_table(table: dict, file: str, base_dir: Path, chain: tuple[Path, ...]) -> dict:
    """A boat file's table, checked, with its ``base`` (if any) merged under it (without one, it is whole)."""
    own = {key: value for key, value in resolve_tables(table, file, "", base_dir).items() if key != "base"}
    if "base" not in table:
        from_table(Boat, own, file, "")
        return own
    _check_partial(Boat, own, file, "")
    base = _base_table(table["base"], file, "base", base_dir, (*chain, Path(file).resolve()))
    return _merged(replaced_models(base, own), own)


def _boat_from_table(table: Any, environment: Environment, file: str, base_dir: Path) -> Boat:
    """``[boat]``: ``preset = "NAME"`` or ``file = "PATH"`` (relative to ``base_dir``), then any tables
    that override some of its values; or the whole boat inline."""
    table = _table(table, file, "boat")
    overrides = {key: value for key, value in table.items() if key not in ("preset", "file")}
    overrides = resolve_tables(overrides, file, "boat", base_dir)
    if ("preset" in table and "file" in table) or not table:
        raise InputError(file, "boat", sorted(table), _BOAT_EXPECTED)
    _check_keys(overrides, [f.name for f in dataclasses.fields(Boat)] + ["preset", "file"], file, "boat")
    if "preset" in table:
        base = preset_table(_choice(table["preset"], file, "boat.preset"))
    elif "file" in table:
        base = _base_table(table["file"], file, "boat.file", base_dir, (), presets=False)
    else:
        return _boat_of(overrides, environment, file, "boat")
    _check_partial(Boat, overrides, file, "boat")
    return _boat_of(_merged(replaced_models(base, overrides), overrides), environment, file, "boat")


def _check_series(series: Any, names: tuple[str, ...], file: str, path: str) -> None:
    """A time series table (``[control.reference]``, a wind schedule): ``times`` non-empty and strictly
    increasing, each field of ``names`` one value per time."""
    times = series.times
    if not times or any(b <= a for a, b in zip(times, times[1:])):
        raise InputError(
            file, f"{path}.times", list(times), "a non-empty array of strictly increasing times (s)"
        )
    units = {f.name: f.metadata["unit"] for f in dataclasses.fields(series)}
    for name in names:
        values = getattr(series, name)
        if len(values) != len(times):
            raise InputError(file, f"{path}.{name}", list(values),
                             f"an array of {len(times)} {name}, one per time of {path}.times ({units[name]})")


def _variant(table: Any, file: str, path: str, key: str, default: str, classes: dict[str, type]) -> Any:
    """A table read into the dataclass ``classes[table[key]]`` (``key`` defaults to ``default``)."""
    table = _table(table, file, path)
    return from_table(classes[_choice(table.get(key, default), file, f"{path}.{key}")], table, file, path)


def _control_from_table(
    table: Any, file: str, mission: Mission | None, path: str = "control"
) -> OpenLoop | HeadingControl | Replay:
    """``[control]``: the dataclass of its ``mode`` (default ``"open_loop"``, ``"heading"`` with a
    mission, which then must be the mode and sets the reference); a ``"replay"`` holds its own
    ``[control.fallback]``, read as ``[control]`` is."""
    if path == "control" and isinstance(table, dict) and table.get("mode") == "replay":
        fallback = _control_from_table(table.get("fallback", {}), file, mission, "control.fallback")
        return _check_replay(from_table(Replay, table, file, path, {"fallback": fallback}), file)
    default = "open_loop" if mission is None else "heading"
    control = _variant(table, file, path, "mode", default, CONTROL_MODES)
    if mission is not None and control.mode != "heading":
        raise InputError(
            file, f"{path}.mode", control.mode, "'heading' with a [mission] (the guidance steers by heading)"
        )
    if mission is not None and control.reference is not None:
        raise InputError(file, f"{path}.reference", problem=f"a [{path}.reference] table with a [mission]",
                         expected="no reference: the mission's guidance sets it")
    if mission is None and control.mode == "heading":
        if control.reference is None:
            raise InputError(file, f"{path}.reference", MISSING, f"a table [{path}.reference]")
        _check_series(control.reference, ("headings",), file, f"{path}.reference")
    return control


def _check_replay(replay: Replay, file: str) -> Replay:
    """A replay's commands: one arrival, kind and value pair per time, times non-decreasing, each command
    arrived by the time it took effect."""
    times = replay.times
    for name in ("arrivals", "kinds", "values"):
        if len(getattr(replay, name)) != len(times):
            raise InputError(file, f"control.{name}", list(getattr(replay, name)),
                             f"an array of {len(times)} {name}, one per time of control.times")
    if any(b < a for a, b in zip(times, times[1:])):
        raise InputError(file, "control.times", list(times), "a non-decreasing array of times (s)")
    for i, (kind, arrival, time) in enumerate(zip(replay.kinds, replay.arrivals, times)):
        if kind not in REPLAY_KINDS:
            raise InputError(file, f"control.kinds[{i}]", kind, " or ".join(map(repr, REPLAY_KINDS)))
        if arrival > time:
            raise InputError(file, f"control.arrivals[{i}]", arrival,
                             f"a time <= control.times[{i}] = {time!r} (s)")
    return replay


def _wind_from_table(table: Any, file: str):
    """``[wind]``: the dataclass of its ``model`` (default ``"constant"``), a schedule's series checked."""
    wind = _variant(table, file, "wind", "model", "constant", WIND_MODELS)
    if wind.model == "schedule":
        _check_series(wind, ("speeds", "directions"), file, "wind")
    return wind


def _mission_from_table(table: Any, file: str) -> Mission:
    """``[mission]``: at least one waypoint, each a pair ``[north, west]`` (m)."""
    mission = from_table(Mission, table, file, "mission")
    if not mission.waypoints:
        raise InputError(file, "mission.waypoints", [], "a non-empty array of [north, west] pairs (m)")
    return mission


def _full_initial(model: str, actuators: str, initial: dict[str, float]) -> dict[str, float]:
    """Every state of the run at its initial value, zero where missing.

    The states are the model's (:data:`STATE_NAMES`) and the actuator angles, which are states with
    ``actuators = "servo"`` and are kept whenever given.
    """
    actuator_names = tuple(n for n in ACTUATOR_STATES if actuators == "servo" or n in initial)
    return {n: float(initial.get(n, 0.0)) for n in STATE_NAMES[model] + actuator_names}


def _initial_from_table(table: Any, model: str, actuators: str, file: str) -> dict[str, float]:
    """``[initial]``: state values by column name (units of ``_STATE_UNITS``); names depend on ``model``."""
    table = _table(table, file, "initial")
    allowed = STATE_NAMES[model] + ACTUATOR_STATES
    _check_keys(table, allowed, file, "initial", f" (model {model!r})")
    values = {n: _number(v, "any", _STATE_UNITS[n], file, f"initial.{n}") for n, v in table.items()}
    return _full_initial(model, actuators, values)


def _check_rows(scenario: Scenario, file: str) -> None:
    """That the run's output rows fit in the memory available (:func:`sailsim.memory.shortfall`)."""
    if words := shortfall(scenario.t_final / scenario.output_dt + 1):
        raise InputError(file, "output_dt", scenario.output_dt,
                         f"a larger value (s) for t_final = {scenario.t_final!r} s: {words}")


def _check_budget(scenario: Scenario, file: str) -> None:
    """That no count of the run exceeds its step budget ``[solver] max_steps``: its steps of at most
    ``max_step``, its output rows, its sample instants (the controller's, a replay's, the sensors', the
    guidance's: each
    starts a step), the points of a gusty wind's grid and the periods of a tide (more than the run has steps
    are more than it resolves).  Past its budget a run stops: such a run, certain to stop, is refused."""
    t_final, budget, control = scenario.t_final, scenario.solver.max_steps, scenario.control
    counts = [("solver.max_step", scenario.solver.max_step, "s", "step", "steps of at most max_step"),
              ("output_dt", scenario.output_dt, "s", "step", "output rows (each a step's work)")]
    for path, law in (("control", control), ("control.fallback", getattr(control, "fallback", None))):
        if isinstance(getattr(law, "sampling", None), float):
            counts.append((f"{path}.sampling", law.sampling, "Hz", "rate", "samples of the controller"))
    if isinstance(control, Replay):
        counts.append(("control.period", control.period, "s", "period", "samples of the commands"))
    if scenario.sensors is not None:
        counts.append(("sensors.rate", scenario.sensors.rate, "Hz", "rate", "updates of the sensors"))
    if scenario.mission is not None:
        counts.append(("mission.rate", scenario.mission.rate, "Hz", "rate", "samples of the guidance"))
    if isinstance(scenario.wind, GustyWind):
        counts.append(("wind.grid_dt", scenario.wind.grid_dt, "s", "grid step", "points of the wind's grid"))
    if isinstance(scenario.current, TidalCurrent):
        counts.append(("current.period", scenario.current.period, "s", "period", "periods of the tide"))
    for path, value, unit, noun, what in counts:
        rate = unit == "Hz"
        if (t_final * value if rate else t_final / value) > budget:
            bound = f"{'<=' if rate else '>='} {budget / t_final if rate else t_final / budget:.3g} {unit}"
            raise InputError(file, path, value, f"a {noun} {bound}: the run of t_final = {t_final:g} s would "
                             f"have more {what} than its budget of solver.max_steps = {budget}")


def scenario_from_dict(data: dict, file: str = "<scenario>", base_dir: str | Path = ".") -> Scenario:
    """A validated, fully resolved :class:`Scenario` from a parsed scenario table.

    ``file`` names the source in errors; a ``[boat] file`` is relative to ``base_dir``.  The boat's
    6-DOF defaults are filled for the scenario's environment, and ``initial`` holds every state of the
    run (zero where not given).  Cross-field checks: ``output_dt <= t_final``; the run's counts within its
    step budget (:func:`_check_budget`); a ``[control.reference]``
    (series checked) without a ``[mission]`` and none with one; a wind schedule's series.
    """
    return _scenario_of(data, file, Path(base_dir), {}, {})


#: The parts of a scenario that :func:`scenario_reader` reuses -> the top-level keys each part reads: the
#: tables read apart, those read with the rest of the table (``_TABLE_PARTS``) and the memory check.
_PART_KEYS = {"environment": ("environment",), "mission": ("mission",), "wind": ("wind",),
              "boat": ("boat", "environment"), "current": ("current",), "control": ("control", "mission"),
              "actuators": ("actuators",), "solver": ("solver",), "sensors": ("sensors",),
              "rows": ("t_final", "output_dt"), "initial": ("initial", "model", "actuators")}
_TABLE_PARTS = ("actuators", "solver", "sensors")


def scenario_reader(file: str, base_dir: str | Path, varying) -> typing.Callable[[dict], Scenario]:
    """:func:`scenario_from_dict` for many tables that differ only in the top-level keys ``varying``
    (``"wind"``, ``"boat"``, ``"t_final"``: those of the fields swept): each table read with the same
    checks and errors, except that a part that reads none of ``varying`` (the environment, boat, wind,
    current, mission, control, actuators, solver, sensors or initial state, and the check that the output
    rows fit in memory: :data:`_PART_KEYS`) is read once, from the first table read without an error, and
    reused."""
    varying, kept, base_dir = set(varying), {}, Path(base_dir)
    reused = [name for name, keys in _PART_KEYS.items() if not varying.intersection(keys)]

    def read(data: dict) -> Scenario:
        if kept:
            return _scenario_of(data, file, base_dir, kept, {})
        parts: dict = {}
        scenario = _scenario_of(data, file, base_dir, {}, parts)
        kept.update((name, parts[name]) for name in reused)
        return scenario

    return read


def _scenario_of(data: dict, file: str, base_dir: Path, known: dict, parts: dict) -> Scenario:
    """:func:`scenario_from_dict`, with the parts (keys of :data:`_PART_KEYS`) in ``known`` taken from it
    instead of read; ``parts`` gets every part as read or taken."""

    def part(name: str, read: typing.Callable[[], Any]) -> Any:
        parts[name] = known[name] if name in known else read()
        return parts[name]

    data = _table(data, file, "")
    environment = part("environment",
                       lambda: from_table(Environment, data.get("environment", {}), file, "environment"))
    if "boat" not in data:
        raise InputError(file, "boat", MISSING, _BOAT_EXPECTED)
    mission = part("mission",
                   lambda: _mission_from_table(data["mission"], file) if "mission" in data else None)
    wind = part("wind", lambda: _wind_from_table(data.get("wind", {}), file))
    given = {
        "environment": environment,
        "boat": part("boat", lambda: _boat_from_table(data["boat"], environment, file, base_dir)),
        "wind": wind,
        "current": part("current", lambda: _variant(data.get("current", {}), file, "current", "model",
                                                    "constant", CURRENT_MODELS)),
        "mission": mission,
        "control": part("control", lambda: _control_from_table(data.get("control", {}), file, mission)),
        "initial": dict(known.get("initial", {})),  # needs the model and actuators: read below if not known
        **{name: known[name] for name in _TABLE_PARTS if name in known},
    }
    scenario = from_table(Scenario, data, file, "", given)
    parts.update((name, getattr(scenario, name)) for name in _TABLE_PARTS)
    foils = (scenario.boat.sail, scenario.boat.rudder, scenario.boat.keel)
    if scenario.forces == "simplified" and any(foil.model != "paper" for foil in foils):
        raise InputError(file, "forces", "simplified", "'exact' with a foil model other than 'paper': the "
                         "simplified force (12) holds for model (11) only")
    if scenario.output_dt > scenario.t_final:
        raise InputError(
            file, "output_dt", scenario.output_dt, f"a number <= t_final = {scenario.t_final!r} (s)"
        )
    part("rows", lambda: _check_rows(scenario, file))
    _check_budget(scenario, file)
    origin = scenario.origin
    if origin is not None and not (-90 < origin[0] < 90 and -180 <= origin[1] <= 180):
        raise InputError(file, "origin", list(origin),
                         "[latitude, longitude] in degrees, latitude in (-90, 90), longitude in [-180, 180]")
    if "initial" in known:
        parts["initial"] = known["initial"]
    else:
        initial = part("initial", lambda: _initial_from_table(data.get("initial", {}), scenario.model,
                                                              scenario.actuators.kind, file))
        scenario = dataclasses.replace(scenario, initial=dict(initial))
    _check_angles(scenario, file)
    return scenario


def _check_angles(scenario: Scenario, file: str) -> None:
    """That each actuator angle the scenario fixes (open-loop angles, a fixed sail angle, the servos' start)
    is within the boat's travel, ``[boat.limits] delta_s_max, delta_r_max``: the actuator goes no further."""
    limits = scenario.boat.limits
    travel = {"delta_s": ("delta_s_max", limits.delta_s_max), "delta_r": ("delta_r_max", limits.delta_r_max)}
    control = scenario.control
    initial = scenario.initial
    angles = [(f"initial.{name}", name, initial[name]) for name in travel if name in initial]
    for path, law in (("control", control), ("control.fallback", getattr(control, "fallback", None))):
        if isinstance(law, OpenLoop):
            angles += [(f"{path}.{name}", name, getattr(law, name)) for name in travel]
        elif isinstance(law, HeadingControl) and isinstance(law.sail, float):
            angles.append((f"{path}.sail", "delta_s", law.sail))
    for path, name, value in angles:
        limit_name, limit = travel[name]
        if abs(value) > limit:
            raise InputError(file, path, value, f"an angle in [-{limit:.6g}, {limit:.6g}] (rad), the boat's "
                                                f"travel (boat.limits.{limit_name})")


def _as_table(value: Any) -> Any:
    """A dataclass as the table a file would hold: fields by name (None left out), tuples as arrays."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _as_table(getattr(value, f.name)) for f in dataclasses.fields(value)
                if getattr(value, f.name) is not None}
    if isinstance(value, dict):
        return {key: _as_table(v) for key, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_as_table(v) for v in value]
    return value


def load_scenario(path: str | Path) -> Scenario:
    """The validated, fully resolved scenario of a scenario file (see :func:`scenario_from_dict`)."""
    return scenario_from_dict(read_toml(path), str(path), Path(path).parent)


def as_scenario(scenario: Any, source: str = "<scenario>") -> Scenario:
    """``scenario`` as a validated, resolved :class:`Scenario`: a Scenario built in Python or a scenario table
    (a dict, keys as in a file) checked field by field as a file is (:func:`scenario_from_dict`, errors
    naming ``source``), or a path (``str`` or ``Path``) read by :func:`load_scenario`; anything else raises
    :class:`InputError`."""
    if isinstance(scenario, Scenario):
        return scenario_from_dict(_as_table(scenario), source)
    if isinstance(scenario, dict):
        return scenario_from_dict(scenario, source)
    if isinstance(scenario, (str, Path)):
        return load_scenario(scenario)
    raise InputError(source, problem=f"got a value of type {type(scenario).__name__}",
                     expected="a sailsim.Scenario, a scenario table (a dict, keys as in a scenario file) or "
                              "the path of a scenario file")


# ---------------------------------------------------------------------------------------------- writing


def _toml_string(s: str) -> str:
    escaped = "".join(
        "\\" + c if c in '"\\' else f"\\u{ord(c):04x}" if c < " " or c == "\x7f" else c for c in s)
    return f'"{escaped}"'


def _toml_value(v: Any) -> str:
    """A TOML value: floats by ``repr`` (exact round trip), ``inf``, integers, booleans, arrays, strings."""
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    v = float(v)
    return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)


def _toml_tables(obj: Any, prefix: str = "") -> list[str]:
    """Lines of ``obj`` (a dataclass or a dict of floats) as the TOML table ``prefix``, sub-tables after.

    Dataclass keys carry their doc and unit as a comment; ``None`` fields (derived defaults) are left out.
    """
    if isinstance(obj, dict):
        items = [(k, v, f"[{_STATE_UNITS[k]}]") for k, v in obj.items()]
    else:
        items = [(f.name, getattr(obj, f.name),
                  f.metadata["doc"] + ("" if f.metadata["unit"] == "-" else f" [{f.metadata['unit']}]"))
                 for f in dataclasses.fields(obj)]
    lines = [f"[{prefix}]"] if prefix else []
    tables = []
    for key, value, comment in items:
        if dataclasses.is_dataclass(value) or isinstance(value, dict):
            tables += _toml_tables(value, _join(prefix, key))
        elif value is not None:
            lines.append(f"{key} = {_toml_value(value)}  # {comment}")
    return lines + [""] + tables


def scenario_to_toml(scenario: Scenario) -> str:
    """The fully resolved scenario as TOML: every default written, the boat inline with its completed
    [boat.six_dof], ``[initial]`` with every state of the run; :func:`scenario_from_dict` of the parsed
    text gives back the scenario (as resolved by the loader)."""
    resolved = dataclasses.replace(
        scenario,
        boat=complete_six_dof(scenario.boat, scenario.environment),
        initial=_full_initial(scenario.model, scenario.actuators.kind, scenario.initial),
    )
    header = "# Written by sailsim: the fully resolved scenario, it reproduces the run.\n"
    return header + "\n".join(_toml_tables(resolved)).rstrip() + "\n"


def boat_to_toml(boat: Boat) -> str:
    """A boat file for ``boat`` (read it with :func:`load_boat`); ``None`` six_dof fields are left out."""
    header = f"# Boat file written by sailsim: boat {boat.name!r}.\n"
    return header + "\n".join(_toml_tables(boat)).rstrip() + "\n"


def field_unit(scenario: Scenario, field: str) -> str:
    """The unit of the dotted scenario ``field`` as its metadata gives it (``"m/s"``, ``"rad"``; ``"1"``:
    dimensionless; ``"-"``: words, tables and names that are no field)."""
    value, unit = scenario, "-"
    for key in field.split("."):
        if isinstance(value, dict):  # [initial]: state values by column name
            return _STATE_UNITS.get(key, "-")
        fields = dataclasses.fields(value) if dataclasses.is_dataclass(value) else ()
        found = [f for f in fields if f.name == key]
        if not found:
            return "-"
        unit, value = found[0].metadata.get("unit", "-"), getattr(value, key)
    return unit


@contextlib.contextmanager
def writing(path: str | Path):
    """Around a write of ``path``: an ``OSError`` raised without a file name (a full disk, say) gets it."""
    try:
        yield Path(path)
    except OSError as error:
        if error.filename is None:
            error.filename = str(path)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` (an error names the file)."""
    with writing(path) as path:
        path.write_text(text)
    return path


def write_columns(path: str | Path, columns: dict) -> Path:
    """A CSV of named columns (a header row, then one row per index), floats by ``repr`` (exact)."""
    with writing(path) as path, path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(columns))
        for row in zip(*columns.values()):
            writer.writerow([repr(float(value)) for value in row])
    return path

"""The speed polar by simulation, the paper's method (section 5, Fig. 3), and its files.

For each true wind speed ``tws`` and true wind angle ``twa`` of a grid, and each sail angle of a grid,
one run of :func:`sailsim.sim.simulate`: the wind blows from North (``direction = 0``), the boat starts
on the heading ``psi_r = -twa`` (so that the wind comes ``twa`` off the bow, positive from port) at
``initial_speed``, and the heading controller of section 4.1 with ``k4 = 0`` (the paper's setting, no
disturbance estimate; ``PolarOptions.k4``) holds ``psi_r`` with the sail held at the grid's angle, set
on the leeward side (``delta_s = sign(twa) |delta_s|``, positive for ``twa >= 0``).  Each run is judged
on its last two windows of ``window`` seconds:

- its **speed** is the mean speed over ground in the last window (no current: the speed through the water);
- it is **steady** when the means of the last two windows differ by at most
  ``steady_tol * speed + speed_tol``;
- it **holds the heading** when ``|psi - psi_r| <= heading_tol`` all through the last window;
- it is **valid** when it succeeded, is steady, holds the heading and moves ahead (mean surge ``u > 0``).

The polar at ``(tws, twa)`` is the envelope over sail angles: the valid run of largest speed; where no
run is valid (head to wind: the sail gives no forward force, the boat stops, falls off or drifts back)
the speed is 0 and the angles NaN (``sailable = 0``).  With ``sail = "optimal"`` each ``(tws, twa)`` has one
run, sail trimmed by the rule of section 4.2: the optimal-sail polar.

Engines (``PolarOptions.engine``): ``"batched"`` (the default) runs the cases together on the fixed-step
engine (:func:`sailsim.sim.simulate_scenarios`: RK4 at ``PolarOptions.dt``, the continuous heading law
sampled every step), its history recorded every ``output_dt``, one batch per
:func:`sailsim.sim.scenarios.batch_key`; cases that engine cannot run
(:func:`sailsim.sim.scenarios.unbatchable`, or an ``output_dt`` that is not a multiple of ``dt``) and
``"scipy"`` run one :func:`sailsim.sim.simulate` each (the scenario's variable-step solver).  Either way
each case is judged by the same function on the rows at ``output_dt``.

Files: ``polar.csv`` (one row per ``(tws, twa)``, SI units and rad), the runs' CSV, and the
tab-separated table of sailing software (OpenCPN, qtVlm, Expedition): first cell ``TWA\\TWS``, wind
speeds in knots across, true wind angles in degrees down, boat speeds in knots.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..builders import point_of_sail
from ..io import write_columns, write_text
from ..params import Boat, Environment
from ..physics.frames import wrap_angle
from ..presets import complete_six_dof
from ..scenario import Scenario
from ..sim import simulate, simulate_scenarios
from ..sim.result import Result
from ..sim.scenarios import batch_key, unbatchable

__all__ = ["KNOT", "ENGINES", "PolarOptions", "Polar", "polar_scenario", "speed_polar", "key_figures",
           "write_table", "read_table"]

#: One knot in m/s (display boundary only).
KNOT = 1852.0 / 3600.0

#: Columns of the runs, one row per ``(tws, twa, delta_s)``.
CASE_COLUMNS = ("tws", "twa", "sail", "speed", "delta_s", "leeway", "delta_r", "u", "heading_error",
                "change", "steady", "held", "valid")


@dataclass(frozen=True)
class PolarOptions:
    """How each run is made and judged; SI units and rad.

    ``t_final`` (s) each run; ``window`` (s) the averaging window (default: the last quarter);
    ``steady_tol`` (1) and ``speed_tol`` (m/s) the steadiness test; ``heading_tol`` (rad) the largest
    heading error that counts as held; ``initial_speed`` (m/s) the surge at the start; ``output_dt``
    (s) the sampling of each run; ``workers`` the processes (None: one per CPU; 1: none); ``k4``
    (1/s) the gain of the disturbance estimate (0: the paper's setting, which leaves a steady heading
    error: the default boat bears away by up to 6 deg in 6 m/s of wind; ``k4 > 0`` removes it);
    ``engine``: ``"batched"`` (fixed-step RK4 at ``dt`` (s), all cases in one batch, ``workers`` unused)
    or ``"scipy"`` (one variable-step solve per case) (see the module docstring).
    """

    t_final: float = 30.0
    window: float = 7.5
    steady_tol: float = 0.02
    speed_tol: float = 0.01
    heading_tol: float = math.radians(10.0)
    initial_speed: float = 0.5
    output_dt: float = 1.0
    environment: Environment = field(default_factory=Environment)
    forces: str = "exact"
    workers: int | None = None
    k4: float = 0.0
    engine: str = "batched"
    dt: float = 0.05


@dataclass(frozen=True)
class Polar:
    """A speed polar: ``columns`` (each ``(n_rows,)``, one row per ``(tws, twa)``, rows by ``tws`` then
    ``twa``) and, when made by simulation, ``cases`` (one row per run).  SI units and rad:
    ``tws, speed`` m/s; ``twa, delta_s, leeway, delta_r, heading_error`` rad; ``sailable`` 0 or 1.
    ``cases`` adds ``sail`` (the grid's angle, or NaN for the optimal rule), ``u`` (m/s), ``change``
    (m/s, between the last two windows) and the flags ``steady, held, valid``."""

    columns: dict[str, np.ndarray]
    cases: dict[str, np.ndarray] | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["twa"])

    def grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(tws (m), twa (n), speed (n, m))``: the polar as a table (m/s, rad, m/s)."""
        tws, twa = np.unique(self["tws"]), np.unique(self["twa"])
        speed = np.full((len(twa), len(tws)), np.nan)
        speed[np.searchsorted(twa, self["twa"]), np.searchsorted(tws, self["tws"])] = self["speed"]
        return tws, twa, speed

    def to_csv(self, path) -> Path:
        """Write ``polar.csv``: the columns, SI units and rad."""
        return write_columns(path, self.columns)


def polar_scenario(boat: Boat, model: str, options: PolarOptions, tws: float, twa: float, sail) -> Scenario:
    """The scenario of one run of the polar (see the module docstring): ``tws`` (m/s), ``twa`` (rad),
    ``sail`` a sail-angle magnitude (rad, set leeward) or ``"optimal"``."""
    return point_of_sail(twa, tws, boat=boat, sail=sail, model=model, t_final=options.t_final,
                         output_dt=options.output_dt, initial_speed=options.initial_speed, k4=options.k4,
                         forces=options.forces, environment=options.environment)


#: ``PolarOptions.engine`` -> how the cases run.
ENGINES = ("batched", "scipy")


def _run(boat: Boat, model: str, options: PolarOptions, tws: float, twa: float, sail) -> dict[str, float]:
    """One run of the polar on the scipy path: its figures, a row of ``CASE_COLUMNS``."""
    return _judge(simulate(polar_scenario(boat, model, options, tws, twa, sail)), options, tws, twa, sail)


def _judge(result: Result, options: PolarOptions, tws: float, twa: float, sail) -> dict[str, float]:
    """The figures of one run (see the module docstring) from its rows, whichever engine made them:
    a row of ``CASE_COLUMNS``."""
    psi_r = -twa
    row = {"tws": tws, "twa": twa, "sail": math.nan if sail == "optimal" else float(sail)}
    if not result.success:
        return (
            row | {name: math.nan for name in CASE_COLUMNS[3:-3]} | {"steady": 0.0, "held": 0.0, "valid": 0.0}
        )
    t_end, w = options.t_final, options.window
    last = result.t > t_end - w - 1e-9
    before = (result.t > t_end - 2 * w - 1e-9) & ~last
    speed = float(np.mean(result["speed"][last]))
    change = abs(speed - float(np.mean(result["speed"][before])))
    error = float(np.max(np.abs(wrap_angle(result["psi"][last] - psi_r))))
    steady = change <= options.steady_tol * speed + options.speed_tol
    held = error <= options.heading_tol
    u = float(np.mean(result["u"][last]))
    mean = {name: float(np.mean(result[name][last])) for name in ("delta_s", "leeway", "delta_r")}
    return (
        row
        | mean
        | {
            "speed": speed,
            "u": u,
            "heading_error": error,
            "change": change,
            "steady": float(steady),
            "held": float(held),
            "valid": float(steady and held and u > 0.0),
        }
    )


def _run_packed(task) -> dict[str, float]:
    return _run(*task)


def _run_batched(tasks, options: PolarOptions, progress) -> dict[int, dict[str, float]]:
    """The tasks the batched engine can run, one batch per :func:`batch_key`: index -> row.  The others
    are left out (for the scipy path)."""
    record = round(options.output_dt / options.dt)
    if record < 1 or abs(record * options.dt - options.output_dt) > 1e-9 * options.output_dt:
        return {}  # the rows at output_dt are not steps of the engine
    groups: dict[tuple, list[tuple[int, Scenario]]] = {}
    for i, task in enumerate(tasks):
        scenario = polar_scenario(*task)
        if unbatchable(scenario, options.dt) is None:
            groups.setdefault(batch_key(scenario), []).append((i, scenario))
    rows: dict[int, dict[str, float]] = {}
    for members in groups.values():
        batch = simulate_scenarios([scenario for _, scenario in members], dt=options.dt, mean_columns=(),
                                   record_every=record)
        for k, (i, _) in enumerate(members):
            _, _, _, tws, twa, sail = tasks[i]
            rows[i] = _judge(batch.trajectory(k), options, tws, twa, sail)
        if progress:
            progress(len(rows), len(tasks))
    return rows


def speed_polar(boat: Boat, tws, twa, sail, model: str = "3dof", options: PolarOptions = PolarOptions(),
                progress: Callable[[int, int], None] | None = None) -> Polar:
    """The speed polar of ``boat`` by simulation (module docstring).

    ``tws``: true wind speeds (m/s, ``(m,)``); ``twa``: true wind angles (rad, ``(n,)``, from the bow,
    positive from port); ``sail``: sail-angle magnitudes ``|delta_s|`` (rad, ``(k,)``), or ``"optimal"``
    for the sail rule of section 4.2; ``model``: ``"3dof"``, ``"4dof"`` or ``"6dof"``.  ``progress(done,
    total)`` is called as runs finish.  ``options.engine`` picks the engine (module docstring); runs on the
    scipy path are spread over ``options.workers`` processes.  A ``window`` outside ``[output_dt,
    t_final / 2]`` or an unknown engine raises ValueError.
    """
    if options.engine not in ENGINES:
        raise ValueError(f"engine {options.engine!r}: expected one of {', '.join(ENGINES)}")
    if not options.output_dt <= options.window <= options.t_final / 2:
        raise ValueError(
            f"window = {options.window!r} s: expected between output_dt = {options.output_dt!r} s and "
            f"t_final / 2 = {options.t_final / 2!r} s (two windows, each with a row)"
        )
    tws = [float(x) for x in np.atleast_1d(tws)]
    twa = [float(x) for x in np.atleast_1d(twa)]
    sails = (
        ["optimal"]
        if isinstance(sail, str) and sail == "optimal"
        else [float(x) for x in np.atleast_1d(sail)]
    )
    boat = complete_six_dof(boat, options.environment)
    tasks = [(boat, model, options, s, a, d) for s in tws for a in twa for d in sails]
    done = _run_batched(tasks, options, progress) if options.engine == "batched" else {}
    left = [i for i in range(len(tasks)) if i not in done]
    for i, row in zip(left, _run_scipy([tasks[i] for i in left], options, progress, len(done), len(tasks))):
        done[i] = row
    rows = [done[i] for i in range(len(tasks))]
    cases = {name: np.array([row[name] for row in rows]) for name in CASE_COLUMNS}
    return Polar(columns=_envelope(cases, len(sails)), cases=cases)


def _run_scipy(tasks, options: PolarOptions, progress, before: int, total: int):
    """The rows of ``tasks`` on the scipy path, in order, over ``options.workers`` processes; ``progress``
    counts from ``before`` of ``total``."""
    if not tasks:
        return []
    workers = min(options.workers or os.cpu_count() or 1, len(tasks))
    rows = []
    if workers > 1:
        # not fork: the caller may hold threads (JAX, BLAS) that a forked child would deadlock on
        method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method)) as pool:
            for row in pool.map(_run_packed, tasks, chunksize=max(1, len(tasks) // (8 * workers))):
                rows.append(row)
                if progress:
                    progress(before + len(rows), total)
    else:
        for task in tasks:
            rows.append(_run_packed(task))
            if progress:
                progress(before + len(rows), total)
    return rows


def _envelope(cases: dict[str, np.ndarray], per_point: int) -> dict[str, np.ndarray]:
    """Per ``(tws, twa)`` (``per_point`` consecutive runs each), the valid run of largest speed."""
    valid = cases["valid"].reshape(-1, per_point) > 0
    speed = np.where(valid, cases["speed"].reshape(-1, per_point), -np.inf)
    best = np.argmax(speed, axis=1)
    sailable = valid.any(axis=1)
    rows = np.arange(len(best)) * per_point + best
    columns = {"tws": cases["tws"][rows], "twa": cases["twa"][rows]}
    for name in ("speed", "delta_s", "leeway", "delta_r", "heading_error"):
        columns[name] = np.where(sailable, cases[name][rows], 0.0 if name == "speed" else np.nan)
    columns["sailable"] = sailable.astype(float)
    return columns


def key_figures(polar: Polar) -> list[dict[str, float]]:
    """Per wind speed: ``tws`` (m/s), ``best_speed`` (m/s) and its ``best_twa`` (rad), and ``closest_twa``
    (rad), the smallest ``|twa|`` of the grid with a positive speed (NaN where none)."""
    figures = []
    for tws in np.unique(polar["tws"]):
        rows = polar["tws"] == tws
        speed, twa = polar["speed"][rows], np.abs(polar["twa"][rows])
        best = int(np.argmax(speed))
        positive = twa[speed > 0.0]
        figures.append({"tws": float(tws), "best_speed": float(speed[best]), "best_twa": float(twa[best]),
                        "closest_twa": float(positive.min()) if positive.size else math.nan})
    return figures


def write_table(path, polar: Polar) -> Path:
    """The sailing-software table (tab-separated, first cell ``TWA\\TWS``): wind speeds in knots (2
    decimals) across, true wind angles in degrees (1 decimal) down, boat speeds in knots (2 decimals)."""
    tws, twa, speed = polar.grid()
    lines = ["\t".join(["TWA\\TWS", *(f"{s / KNOT:.2f}" for s in tws)])]
    for angle, row in zip(twa, speed):
        lines.append("\t".join([f"{math.degrees(angle):.1f}", *(f"{v / KNOT:.2f}" for v in row)]))
    return write_text(path, "\n".join(lines) + "\n")


def read_table(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a sailing-software polar table (tabs, or ``;``/``,``/spaces; first cell ``TWA\\TWS`` or
    ``twa/tws``): ``(tws_kn (m), twa_deg (n), speed_kn (n, m))``, in knots and degrees as written."""
    rows = []
    for line in Path(path).read_text().splitlines():
        cells = line.replace(";", "\t").replace(",", "\t").split()
        if cells:
            rows.append(cells)
    if not rows or rows[0][0].lower() not in ("twa\\tws", "twa/tws"):
        raise ValueError(f"{path}: not a polar table (first cell {rows[0][0] if rows else ''!r}, "
                         "expected 'TWA\\TWS' or 'twa/tws')")
    tws = np.array([float(x) for x in rows[0][1:]])
    body = np.array([[float(x) for x in row] for row in rows[1:]]).reshape(len(rows) - 1, len(tws) + 1)
    return tws, body[:, 0], body[:, 1:]

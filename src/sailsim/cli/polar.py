"""``sailsim polar``: the speed polar by simulation (the paper's Fig. 3) and the optimal-sail polar."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..analysis.equilibrium import equilibrium_polar
from ..analysis.polar import ENGINES, PolarOptions, key_figures, speed_polar, write_table
from ..io import InputError, write_columns
from ..memory import shortfall
from ..plot import plot_polar
from .arguments import add_boat_and_model, boat_of, float_list, positive
from .output import prepare, record
from .progress import ProgressBar

#: Defaults of the command line (and of ``sailsim reproduce``): wind speeds (m/s), grid steps (deg).
TWS = (5.0,)
TWA_STEP_DEG = 5.0
SAIL_STEP_DEG = 15.0
#: The files ``polar`` may write into its ``--out`` directory.
OUTPUTS = ["polar.csv", "polar_optimal.csv", "polar_cases.csv", "polar.pol", "polar.png"]


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "polar", help="speed polar by simulation (Fig. 3) or from the steady state",
        description="For each true wind speed, true wind angle (0-180 deg) and sail angle (0 to the sail "
                    "limit, leeward), simulate the boat held on its heading by the heading controller "
                    "(k4 = 0) and keep its steady speed; the polar is the envelope over sail angles. "
                    "Also the polar with the optimal sail rule. Writes DIR/polar.csv (SI units, rad), "
                    "polar_optimal.csv, polar_cases.csv (every run), polar.pol (the TWA x TWS table of "
                    "sailing software, knots and degrees) and polar.png. With --method equilibrium, no runs: "
                    "the steady state of the 3-DOF model is solved directly for each point, the best sail "
                    "angle refined from the sail grid (polar.csv, polar.pol and polar.png only).")
    parser.add_argument("--method", choices=("simulation", "equilibrium"), default="simulation",
                        help="simulation (the paper's method, default) or equilibrium (steady state, 3dof)")
    parser.add_argument("--tws", type=float_list, default=list(TWS), metavar="LIST",
                        help="true wind speeds, m/s, comma-separated (default: 5)")
    parser.add_argument("--twa-step-deg", type=positive, default=TWA_STEP_DEG, metavar="DEG",
                        help=f"true wind angle step, deg (default: {TWA_STEP_DEG:g})")
    parser.add_argument("--sail-step-deg", type=positive, default=SAIL_STEP_DEG, metavar="DEG",
                        help=f"sail angle step, deg (default: {SAIL_STEP_DEG:g})")
    add_boat_and_model(parser)
    parser.add_argument("--t-final", type=positive, default=PolarOptions.t_final, metavar="S",
                        help=f"duration of each run, s; the steady speed is judged on its last quarter "
                             f"(default: {PolarOptions.t_final:g})")
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default=PolarOptions.engine,
        help=f"batched (all runs together, RK4 at dt = {PolarOptions.dt:g} s, default) or scipy "
        "(one variable-step solve per run)",
    )
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="processes of the scipy engine (default: one per CPU)")
    parser.add_argument("--out", default="out", help="output directory (default: out)")
    parser.set_defaults(run=run)


def grid_deg(step: float, stop: float) -> np.ndarray:
    """``0, step, 2 step, ...`` up to ``stop`` (deg, ``stop`` included when a multiple), in rad."""
    return np.radians(step * np.arange(math.floor(stop / step + 1e-9) + 1))


def write_polars(out: Path, boat, tws, twa, sails, model: str, options: PolarOptions):
    """Compute the sail-grid and the optimal-sail polars, write their files and figure into ``out``;
    returns ``(polar, optimal, paths)``."""
    with ProgressBar("polar, sail grid   ") as bar:
        polar = speed_polar(boat, tws, twa, sails, model, options, progress=bar)
    with ProgressBar("polar, optimal sail") as bar:
        optimal = speed_polar(boat, tws, twa, "optimal", model, options, progress=bar)
    paths = [polar.to_csv(out / "polar.csv"), optimal.to_csv(out / "polar_optimal.csv"),
             write_columns(out / "polar_cases.csv", polar.cases), write_table(out / "polar.pol", polar)]
    speeds = ", ".join(f"{s:g}" for s in tws)
    paths.append(plot_polar(polar, out / "polar.png", optimal,
                            title=f"Speed polar, true wind {speeds} m/s from the top ({model})"))
    return polar, optimal, paths


def run(args) -> int:
    if any(s <= 0 for s in args.tws):
        raise InputError("command line", "--tws", args.tws, "wind speeds > 0 (m/s)")
    if args.workers is not None and args.workers < 1:
        raise InputError("command line", "--workers", args.workers, "an integer >= 1")
    if args.t_final < 4 * PolarOptions.output_dt:
        raise InputError("command line", "--t-final", args.t_final,
                         f"at least {4 * PolarOptions.output_dt:g} s (judged on two quarters, rows every "
                         f"{PolarOptions.output_dt:g} s)")
    boat = boat_of(args)
    n_twa = math.floor(180.0 / args.twa_step_deg + 1e-9) + 1
    n_sails = math.floor(math.degrees(boat.limits.delta_s_max) / args.sail_step_deg + 1e-9) + 1
    rows = len(args.tws) * n_twa * (n_sails + 1) * (args.t_final / PolarOptions.output_dt + 1)
    if words := shortfall(rows):  # every run's rows (the sail grid's and the optimal sail's) at once
        step = "--twa-step-deg" if n_twa >= n_sails else "--sail-step-deg"
        raise InputError("command line", step, getattr(args, step[2:].replace("-", "_")),
                         f"a larger step (deg): {words}")
    twa = grid_deg(args.twa_step_deg, 180.0)
    sails = grid_deg(args.sail_step_deg, math.degrees(boat.limits.delta_s_max))
    options = dataclasses.replace(PolarOptions(), t_final=args.t_final, window=args.t_final / 4,
                                  workers=args.workers, engine=args.engine)
    out = prepare(args.out, OUTPUTS, [args.boat] if args.boat else [])
    if args.method == "equilibrium":
        if args.model != "3dof":
            raise InputError("command line", "--model", args.model, "'3dof' with --method equilibrium")
        polar = equilibrium_polar(boat, args.tws, twa, sail_angles=sails)
        polars = (("equilibrium", polar),)
        paths = [polar.to_csv(out / "polar.csv"), write_table(out / "polar.pol", polar),
                 plot_polar(polar, out / "polar.png", title="Steady-state polar, true wind "
                            f"{', '.join(f'{s:g}' for s in args.tws)} m/s from the top (3dof)")]
    else:
        polar, optimal, paths = write_polars(out, boat, args.tws, twa, sails, args.model, options)
        polars = (("sail grid", polar), ("optimal sail", optimal))
    record(out, paths)
    for name, p in polars:
        for f in key_figures(p):
            print(f"{name}, tws {f['tws']:g} m/s: best speed {f['best_speed']:.3f} m/s at twa "
                  f"{math.degrees(f['best_twa']):.0f} deg; closest to the wind with positive speed: "
                  f"{math.degrees(f['closest_twa']):.0f} deg")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0

"""``sailsim reproduce --out DIR``: the paper's experiments (section 5) with its settings, in one command."""

from __future__ import annotations

import dataclasses
import math
import os
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..analysis.polar import KNOT, PolarOptions, key_figures
from ..analysis.step_response import step_scenario
from ..io import InputError, write_text
from ..presets import DEFAULT_BOAT
from .output import prepare, record
from .polar import OUTPUTS as POLAR_OUTPUTS
from .polar import SAIL_STEP_DEG, TWA_STEP_DEG, TWS, grid_deg, write_polars
from .step_response import OUTPUTS as STEP_OUTPUTS
from .step_response import describe, write_step_response


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce", help="the paper's experiments: Fig. 3 polar and Fig. 4 step response",
        description="Run the heading step response of Fig. 4 and the speed polar of Fig. 3 with the paper's "
                    "settings (3-DOF model, default boat, true wind 5 m/s) and write every CSV, figure and "
                    "DIR/summary.md with the key figures.")
    parser.add_argument("--out", default="out", help="output directory (default: out)")
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="processes of the scipy engine (default: one per CPU)",
    )
    parser.set_defaults(run=run)


def _deg(angle: float) -> str:
    return "none" if math.isnan(angle) else f"{math.degrees(angle):.0f}"


def _machine() -> str:
    """`` on N CPUs, load average L`` (the load where the platform tells it): what wall times depend on."""
    load = f", load average {os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else ""
    return f" on {os.cpu_count()} CPUs{load}"


def summary(wall: float, options: PolarOptions, polar, optimal, step, metrics, files) -> str:
    """The text of ``summary.md``; ``step`` is the step response's scenario."""
    control = step.control
    reference = control.reference
    cases = polar.cases
    runs = len(cases["valid"])
    lines = [
        "# sailsim reproduce: the paper's experiments (section 5)",
        "",
        f"sailsim {__version__}, 3-DOF model, default boat; wall time {wall:.1f} s{_machine()}.",
        "",
        "## Speed polar (Fig. 3)",
        "",
        f"True wind {', '.join(f'{s:g}' for s in TWS)} m/s; "
        f"true wind angles 0-180 deg every {TWA_STEP_DEG:g} deg; "
        f"sail angles |delta_s| from 0 to the sail limit every {SAIL_STEP_DEG:g} deg, on the leeward side. "
        f"Each run: {options.t_final:g} s from {options.initial_speed:g} m/s on the heading "
        + (
            f"(batched engine, RK4 at dt = {options.dt:g} s)"
            if options.engine == "batched"
            else "(scipy solve_ivp)"
        )
        + ", held by the "
        f"heading controller with k4 = 0. Steady speed: the mean over the last {options.window:g} s; a run "
        f"counts when it is steady (it differs from the mean of the {options.window:g} s before by at most "
        f"{100 * options.steady_tol:g} % + {options.speed_tol:g} m/s), holds the heading within "
        f"{math.degrees(options.heading_tol):g} deg and moves ahead. "
        "The polar is the envelope over sail angles.",
        "",
        "| polar | tws (m/s) | best speed (m/s) | best speed (kn) | at twa (deg) "
        "| closest twa with speed > 0 (deg) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, p in (("envelope over sail angles", polar), ("optimal sail rule (4.2)", optimal)):
        for f in key_figures(p):
            lines.append(f"| {name} | {f['tws']:g} | {f['best_speed']:.3f} | {f['best_speed'] / KNOT:.2f} | "
                         f"{_deg(f['best_twa'])} | {_deg(f['closest_twa'])} |")
    head = np.abs(polar["twa"]) < 1e-9
    lines += [
        "",
        f"Runs on the sail grid: {runs} ({runs + len(optimal.cases['valid'])} with the optimal sail rule's); "
        f"counted {int(cases['valid'].sum())}; not steady {int(runs - cases['steady'].sum())}; "
        f"heading not held {int(runs - cases['held'].sum())}. Head to wind the polar speed is "
        f"{float(polar['speed'][head].max()) if head.any() else math.nan:.3f} m/s.",
        "",
        "## Heading step response (Fig. 4)",
        "",
        f"True wind {step.wind.speed:g} m/s from {math.degrees(step.wind.direction):g} deg (0: North); "
        "reference "
        + ", then ".join(
            f"{math.degrees(h):g} deg from {t:g} s" for t, h in zip(reference.times, reference.headings)
        )
        + f"; gains {control.k1:g}, {control.k2:g}, {control.k3:g}, {control.k4:g}; sail {control.sail}; "
        "the boat "
        f"starts at {step.initial['u']:g} m/s on the first heading. Settling: within 2 % of the step.",
        "",
        *(f"- {line}" for line in describe(metrics)),
        "",
        "## Files",
        "",
        *(f"- `{Path(f).name}`" for f in files),
        "",
    ]
    return "\n".join(lines)


def run(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise InputError("command line", "--workers", args.workers, "an integer >= 1")
    start = time.monotonic()
    out = prepare(args.out, [*STEP_OUTPUTS, *POLAR_OUTPUTS, "summary.md"])
    result, metrics, step_files = write_step_response(out, step_scenario())
    boat = DEFAULT_BOAT
    options = dataclasses.replace(PolarOptions(), workers=args.workers)
    twa = grid_deg(TWA_STEP_DEG, 180.0)
    sails = grid_deg(SAIL_STEP_DEG, math.degrees(boat.limits.delta_s_max))
    polar, optimal, polar_files = write_polars(out, boat, list(TWS), twa, sails, "3dof", options)
    path = out / "summary.md"
    write_text(path, summary(time.monotonic() - start, options, polar, optimal, result.scenario, metrics,
                               step_files + polar_files))
    record(out, [*step_files, *polar_files, path])
    print(path.read_text())
    print(f"wrote {path} and {len(step_files + polar_files)} files in {out}")
    return 0 if result.success else 1

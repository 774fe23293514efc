"""``sailsim step-response``: the heading step response of the paper's Fig. 4 (or another step)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ..analysis.step_response import step_metrics, step_scenario
from ..io import InputError, scenario_to_toml, write_text
from ..plot import plot_step_response
from ..sim import simulate
from .arguments import add_boat_and_model, boat_of, float_list, positive
from .output import prepare, record

#: The files ``step-response`` may write into its ``--out`` directory.
OUTPUTS = ["step_response.csv", "step_response.toml", "step_response.png"]


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "step-response", help="heading step response (Fig. 4)",
        description="Simulate the heading controller following a step of the heading reference (by default "
                    "the paper's Fig. 4: wind 5 m/s from North, reference 90 deg then 45 deg at 50 s, gains "
                    "4, 1.4, 2.5, 0.2, optimal sail; the boat starts at rest on the first heading). Writes "
                    "DIR/step_response.csv, step_response.png and step_response.toml (the scenario, for "
                    "sailsim simulate) and prints each step's overshoot and 2 % settling time.")
    parser.add_argument("--wind-speed", type=float, default=5.0, metavar="M/S",
                        help="true wind speed, m/s (default: 5)")
    parser.add_argument("--wind-direction-deg", type=float, default=0.0, metavar="DEG",
                        help="where the wind comes from, deg counter-clockwise from North (default: 0)")
    parser.add_argument("--headings-deg", type=float_list, default=[90.0, 45.0], metavar="LIST",
                        help="reference headings, deg counter-clockwise from North (default: 90,45)")
    parser.add_argument("--times", type=float_list, default=[0.0, 50.0], metavar="LIST",
                        help="times each heading starts, s (default: 0,50)")
    parser.add_argument("--gains", type=float_list, default=[4.0, 1.4, 2.5, 0.2], metavar="K1,K2,K3,K4",
                        help="controller gains k1, k2, k3, k4 (default: the paper's 4,1.4,2.5,0.2)")
    parser.add_argument("--sail-deg", type=float, default=None, metavar="DEG",
                        help="hold the sail at this angle, deg (default: the optimal sail rule)")
    parser.add_argument("--t-final", type=positive, default=100.0, metavar="S",
                        help="simulated time, s (default: 100)")
    parser.add_argument("--initial-speed", type=float, default=0.0, metavar="M/S",
                        help="surge at t = 0, m/s (default: 0)")
    add_boat_and_model(parser)
    parser.add_argument("--out", default="out", help="output directory (default: out)")
    parser.set_defaults(run=run)


def write_step_response(out: Path, scenario):
    """Simulate ``scenario``, write its CSV, scenario file and figure into ``out``; returns
    ``(result, metrics, paths)``."""
    result = simulate(scenario)
    metrics = step_metrics(result)
    toml = out / "step_response.toml"
    write_text(toml, scenario_to_toml(scenario))
    paths = [result.to_csv(out / "step_response.csv"), toml,
             plot_step_response(result, out / "step_response.png", metrics)]
    return result, metrics, paths


def describe(metrics) -> list[str]:
    """One line per step: overshoot, settling time and the speed it settles to."""
    lines = []
    for m in metrics:
        settling = f"{m.settling_time:.1f} s" if math.isfinite(m.settling_time) else "not within the run"
        lines.append(
            f"step at {m.t_step:g} s, {math.degrees(m.heading_from):g} -> {math.degrees(m.heading_to):g} "
            f"deg: overshoot {math.degrees(m.overshoot):.2f} deg ({100 * m.overshoot_fraction:.1f} %), "
            f"settling time (band {math.degrees(m.band):.2f} deg) {settling}, speed then {m.speed:.3f} m/s"
        )
    return lines


def run(args) -> int:
    times, headings = args.times, args.headings_deg
    if any(b <= a for a, b in zip(times, times[1:])) or times[0] < 0:
        raise InputError("command line", "--times", times, "increasing times >= 0 (s)")
    if len(headings) != len(times):
        raise InputError(
            "command line", "--headings-deg", headings, f"{len(times)} headings, one per time (deg)"
        )
    if len(args.gains) != 4 or min(args.gains[:3]) <= 0 or args.gains[3] < 0:
        raise InputError("command line", "--gains", args.gains, "k1, k2, k3 > 0 and k4 >= 0")
    if args.wind_speed < 0:
        raise InputError("command line", "--wind-speed", args.wind_speed, "a speed >= 0 (m/s)")
    scenario = step_scenario(
        boat_of(args), model=args.model, wind_speed=args.wind_speed,
        wind_direction=math.radians(args.wind_direction_deg), times=times,
        headings=[math.radians(h) for h in headings], gains=args.gains,
        sail="optimal" if args.sail_deg is None else math.radians(args.sail_deg), t_final=args.t_final,
        initial_speed=args.initial_speed)
    out = prepare(args.out, OUTPUTS, [args.boat] if args.boat else [])
    result, metrics, paths = write_step_response(out, scenario)
    record(out, paths)
    print("\n".join(describe(metrics)))
    print("wrote " + ", ".join(str(p) for p in paths))
    if not result.success:
        print(f"sailsim: step-response: run failed: {result.message}", file=sys.stderr)
        return 1
    return 0

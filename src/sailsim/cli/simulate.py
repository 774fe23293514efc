"""``sailsim simulate SCENARIO --out DIR``: one run, its trajectory and its resolved scenario."""

from __future__ import annotations

import shutil
import sys

from ..animate import animate
from ..io import load_scenario, scenario_to_toml, write_text
from ..plot import plot_track
from ..sim import Run
from .output import prepare, record
from .progress import ProgressBar

#: The files ``simulate`` may write into its ``--out`` directory.
OUTPUTS = ["scenario.toml", "trajectory.csv", "track.png", "animation.gif", "animation.mp4"]


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate", help="simulate one scenario file",
        description="Simulate SCENARIO and write DIR/trajectory.csv and DIR/scenario.toml, the fully "
                    "resolved scenario that reproduces the run.")
    parser.add_argument("scenario", help="scenario file (TOML)")
    parser.add_argument("--out", default="out", help="output directory (default: out)")
    parser.add_argument("--plot", action="store_true", help="also draw the track, DIR/track.png")
    parser.add_argument(
        "--animate",
        nargs="?",
        const="auto",
        choices=("auto", "gif", "mp4"),
        metavar="FORMAT",
        help="also write DIR/animation.gif or .mp4 (FORMAT gif, mp4 (needs ffmpeg) or auto, the "
        "default: mp4 where ffmpeg is on the PATH, else gif)",
    )
    parser.set_defaults(run=run)


def run(args) -> int:
    animation, ffmpeg = None, shutil.which("ffmpeg") is not None
    if args.animate:
        animation = ("mp4" if ffmpeg else "gif") if args.animate == "auto" else args.animate
        if animation == "mp4" and not ffmpeg:
            print(
                "sailsim: error: --animate mp4 needs ffmpeg on the PATH (or use --animate gif)",
                file=sys.stderr,
            )
            return 2
    scenario = load_scenario(args.scenario)
    out = prepare(args.out, OUTPUTS, [args.scenario])
    run = Run(scenario)
    try:
        run.advance(scenario.t_final)
        interrupted = False
    except KeyboardInterrupt:  # keep what was computed: the rows so far are whole
        interrupted = True
    result = run.result()
    written = [write_text(out / "scenario.toml", scenario_to_toml(result.scenario)),  # the engine that ran
               result.to_csv(out / "trajectory.csv")]
    record(out, written)
    if interrupted:
        reached = result.t[-1] if len(result) else run.t  # the last row's time (a segment may be long)
        print(f"sailsim: {args.scenario}: interrupted at t = {reached:.6g} s; wrote the {len(result)} rows "
              f"computed before to {out / 'trajectory.csv'}", file=sys.stderr)
        return 130
    if args.plot and len(result):
        written.append(plot_track(result, out / "track.png"))
        print(f"wrote {written[-1]}")
    if animation and len(result):
        with ProgressBar(f"animation.{animation}") as bar:
            written.append(animate(result, out / f"animation.{animation}", progress=bar))
        print(f"wrote {written[-1]}")
    record(out, written)
    if not result.success:
        print(f"sailsim: {args.scenario}: run failed: {result.message}; "
              f"wrote the {len(result)} rows computed before it to {out / 'trajectory.csv'}", file=sys.stderr)
        return 1
    print(f"wrote {out / 'trajectory.csv'} ({len(result)} rows) and {out / 'scenario.toml'}")
    return 0

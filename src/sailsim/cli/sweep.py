"""``sailsim sweep``: a base scenario swept over the product of axes, batched, resumable."""

from __future__ import annotations

import contextlib
import importlib.util
import sys

from ..analysis import sweep_formats
from ..analysis.sweep import DEFAULT_CHUNK_SIZE, DEFAULT_TASK_CHUNK_SIZE, load_sweep, run_sweep
from ..analysis.sweep_formats import FORMATS
from ..io import InputError
from ..sim.scenarios import BACKENDS
from .progress import ProgressBar


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "sweep", help="many scenarios: a base scenario over the product of axes, batched",
        description="Run the cases of SWEEP.toml (a base scenario and [[axis]] tables over its dotted "
                    "fields; their product is the set of cases) in chunks through the batched engine (RK4 at "
                    "the sweep's dt, default 0.05 s; summaries only; missions, gusty, scheduled and tidal "
                    "wind and current too), the cases it cannot run (durations or sample periods not "
                    "multiples of dt) one by one with the single-boat solver. Appends one row per case to "
                    "DIR/results.csv as chunks finish; a rerun with the same DIR resumes after the last "
                    "finished chunk. With --scheduler each chunk is a task on a Dask cluster, the file the "
                    "same.")
    parser.add_argument("sweep", help="sweep file (TOML)")
    parser.add_argument("--out", default="out", help="output directory (default: out)")
    parser.add_argument("--backend", choices=BACKENDS, default=None,
                        help="batched engine: numpy, or jax (pip install 'sailsim[jax]'); default: numpy, or "
                             "that of the run being resumed")
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        metavar="N",
        help=f"cases per chunk (default: {DEFAULT_CHUNK_SIZE} in this process, {DEFAULT_TASK_CHUNK_SIZE} "
             "with --scheduler, or that of the run being resumed)",
    )
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run each chunk as a Dask task: local:N (a LocalCluster of N worker processes "
                             "for this run) or a running scheduler's address, tcp://host:8786 (pip install "
                             "'sailsim[dask]'); default: in this process")
    parser.add_argument("--format", action="append", choices=tuple(FORMATS), default=[], dest="formats",
                        help="also write the results as DIR/results.parquet (pip install "
                             "'sailsim[parquet]') or, one dimension per axis, DIR/results.nc (pip install "
                             "'sailsim[netcdf]'); repeatable")
    parser.set_defaults(run=run)


def _cluster(address: str | None):
    """A Dask client for ``--scheduler`` (its dashboard printed), or None without one."""
    if address is None:
        return contextlib.nullcontext()
    from ..analysis import sweep_dask
    sweep_dask.parse_scheduler(address)
    try:
        sweep_dask.distributed_module()
    except ImportError as error:
        raise InputError("command line", "--scheduler", address, f"an installed Dask ({error})") from None
    return sweep_dask.connect(address)


def run(args) -> int:
    if args.chunk_size is not None and args.chunk_size < 1:
        raise InputError("command line", "--chunk-size", args.chunk_size, "an integer >= 1")
    if args.backend == "jax" and importlib.util.find_spec("jax") is None:
        raise InputError(
            "command line", "--backend", "jax", "an installed backend: pip install 'sailsim[jax]'"
        )
    sweep = load_sweep(args.sweep)
    formats = tuple(dict.fromkeys(args.formats))
    for name in formats:
        try:
            sweep_formats.check(sweep, name)
        except ImportError as error:
            raise InputError("command line", "--format", name, str(error)) from None
    try:
        with _cluster(args.scheduler) as client:
            if client is not None:
                workers = len(client.nthreads())
                print(f"Dask scheduler {client.scheduler.address}, {workers} workers now; dashboard: "
                      f"{client.dashboard_link}", flush=True)
            with ProgressBar(f"sweep, {len(sweep)} cases") as bar:
                report = run_sweep(sweep, args.out, chunk_size=args.chunk_size, backend=args.backend,
                                   progress=bar, scheduler=client, formats=formats)
    except KeyboardInterrupt:
        print(
            f"sailsim: interrupted; the finished chunks are in {args.out}/results.csv: run the same command "
            "again to go on",
            file=sys.stderr,
        )
        return 130
    done = f" ({report.skipped} done before)" if report.skipped else ""
    print(
        f"{report.cases} cases in {report.chunks} chunk{'s' * (report.chunks != 1)}{done}; "
        f"run now: {report.batched} batched "
        f"(RK4, dt = {sweep.dt:g} s)"
        + "".join(
            f", {count} one by one with sailsim.simulate ({reason})"
            for reason, count in report.single.items()
        )
    )
    if report.failed:
        print(f"{report.failed} runs failed (success = 0 in their rows)")
    for failure in report.failed_chunks:
        first, last = failure["cases"]
        print(f"chunk {failure['chunk']} (cases {first} to {last}) failed twice: {failure['reason']}; its "
              f"rows hold nan and success = 0 (listed in {args.out}/sweep.json)")
    written = ["results.csv", *(FORMATS[name].file for name in formats)]
    print(f"wrote {', '.join(f'{args.out}/{name}' for name in written)}")
    return 1 if report.failed_chunks else 0

"""Sweep scaling on Dask: ``python benchmarks/sweep_scaling.py`` (4-6 minutes on 2 cores).

20,000 closed-loop cases: the paper's Fig. 4 scenario (``examples/step_response.toml``: 3-DOF, default
boat, backstepping heading controller with the optimal sail rule, the controller sampled at every step)
shortened to 10 s with its heading step at 5 s, over 100 wind directions x 200 wind speeds, in chunks
of 1,000 (the default) on the NumPy batched engine (RK4, dt = 0.05 s).  The same sweep runs in this
process, then on a ``LocalCluster`` of 1 and of 2 worker processes (one thread each; the clusters' start
timed apart), in interleaved rounds so that a change in the machine's load hits every configuration,
best of the rounds; each results.csv is checked to be the in-process one byte for byte.  Printed: wall
times, the CPU seconds each run used (workers, client and local scheduler) and per wall second (below
its number of processes when other work takes the cores), what the CPU seconds bound the speed-up of
2 workers at on free cores, the ratios, the load average before, after and between rounds (the machine is
shared), the workers' resident memory, and what one chunk costs (wall time and peak traced memory, by
chunk size), which is what sizing a worker needs.

The ratios, not the times, are the result: on a machine of 2 cores that other work shares, 2 workers
cannot reach 2x, and any load beyond this run's takes from it; with Linux's scheduler autogroup on (it
is printed), the processes of one session share that session's fair share of a busy machine, so the
CPU seconds per wall second show what the run really got.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

from sailsim.analysis.sweep import case_scenario, chunk_cases, load_sweep, run_chunk, run_sweep

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CASES = (100, 200)  # wind directions x wind speeds
CHUNK = 1000
T_FINAL, STEP_AT = 10.0, 5.0
ROUNDS = 3


def write_sweep(folder: Path) -> Path:
    """The benchmark's sweep file (and its base scenario) in ``folder``."""
    base = (EXAMPLES / "step_response.toml").read_text()
    base = base.replace("t_final = 100.0", f"t_final = {T_FINAL}").replace("times = [0.0, 50.0]",
                                                                            f"times = [0.0, {STEP_AT}]")
    assert f"t_final = {T_FINAL}" in base and f"{STEP_AT}]" in base, "examples/step_response.toml changed"
    (folder / "base.toml").write_text(base)
    path = folder / "sweep.toml"
    path.write_text(f"""base = "base.toml"
[[axis]]
field = "wind.direction"
start = -0.5
stop = 0.5
num = {CASES[0]}
[[axis]]
field = "wind.speed"
start = 3.0
stop = 7.0
num = {CASES[1]}
""")
    return path


def autogroup() -> str:
    """Whether Linux groups CPU time by session: then a session's processes share one fair share, and more
    workers in it get no more CPU from a machine that other sessions keep busy."""
    try:
        enabled = Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
    except OSError:
        return "scheduler autogroup: unknown"
    return f"scheduler autogroup: {'on' if enabled else 'off'}"


def load() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def resident_mib() -> float:
    """This process's resident memory (MiB)."""
    import psutil
    return psutil.Process().memory_info().rss / 2**20


def chunk_cost(sweep, size: int) -> tuple[float, float, float]:
    """Wall time (s) of one chunk of ``size`` cases in this process, of building its scenarios alone (s),
    and its peak traced memory (MiB, a third run: tracemalloc slows the Python parts several times)."""
    indices = chunk_cases(0, size, len(sweep))
    wall = timed(lambda: run_chunk(sweep, indices, "numpy"))
    build = timed(lambda: [case_scenario(sweep, i) for i in indices])
    tracemalloc.start()
    run_chunk(sweep, indices, "numpy")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return wall, build, peak / 2**20


def cpu_seconds() -> float:
    """CPU time (user + system, s) this process has used."""
    times = os.times()
    return times.user + times.system


def cluster_cpu_seconds(client) -> float:
    """CPU time (s) the workers of ``client`` and this process (the client, and the local scheduler) have
    used."""
    return sum(client.run(cpu_seconds).values()) + cpu_seconds()


def timed_run(sweep, out: Path, cpu, scheduler=None) -> tuple[float, float]:
    """Wall time (s) of the sweep into ``out`` and the CPU seconds ``cpu()`` counted meanwhile."""
    before = cpu()
    wall = timed(lambda: run_sweep(sweep, out, chunk_size=CHUNK, scheduler=scheduler))
    return wall, cpu() - before


def main() -> None:
    from distributed import Client, LocalCluster

    print(f"sweep scaling: {math.prod(CASES):,} closed-loop cases of {T_FINAL:g} s, chunks of {CHUNK}, "
          f"NumPy, {ROUNDS} rounds; {os.cpu_count()} cores, {autogroup()}; load average before: {load()}")
    with tempfile.TemporaryDirectory() as folder, contextlib.ExitStack() as stack:
        folder = Path(folder)
        sweep = load_sweep(write_sweep(folder))
        clients, starts = {}, {}
        for workers in (1, 2):
            start = time.perf_counter()
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=50)
            stack.enter_context(cluster)
            clients[workers] = stack.enter_context(Client(cluster))
            starts[workers] = time.perf_counter() - start
        names = {None: "in-process", 1: "1 worker", 2: "2 workers"}
        runs = {name: [] for name in names.values()}
        identical, expected = {}, None
        for round_ in range(ROUNDS):  # interleaved, so that a change of the machine's load hits every run
            for workers, name in names.items():
                out = folder / f"{name}-{round_}"
                if workers is None:
                    runs[name].append(timed_run(sweep, out, cpu_seconds))
                else:
                    client = clients[workers]
                    cpu = functools.partial(cluster_cpu_seconds, client)
                    runs[name].append(timed_run(sweep, out, cpu, client))
                expected = expected or (out / "results.csv").read_bytes()  # the first in-process run's
                same = (out / "results.csv").read_bytes() == expected
                identical[name] = identical.get(name, True) and same
            print(f"round {round_ + 1}: " + ", ".join(f"{n} {runs[n][-1][0]:.1f} s" for n in runs)
                  + f"; load average {load()}")
        best = {name: min(walls)[0] for name, walls in runs.items()}
        rss = {workers: max(client.run(resident_mib).values()) for workers, client in clients.items()}
        print("\n| run | cluster start (s) | sweep wall, best (s) | CPU s | CPU s / wall s "
              "| speed-up vs in-process | worker RSS (MiB) | results.csv identical |\n"
              "| --- | --- | --- | --- | --- | --- | --- | --- |")
        cpus = {}
        for workers, name in names.items():
            wall, cpus[name] = min(runs[name])
            start = "" if workers is None else f"{starts[workers]:.1f}"
            memory = "" if workers is None else f"{rss[workers]:.0f}"
            print(f"| {name} | {start} | {wall:.1f} | {cpus[name]:.1f} | {cpus[name] / wall:.2f} "
                  f"| {best['in-process'] / wall:.2f} | {memory} | {'yes' if identical[name] else 'NO'} |")
        print(f"\n2 workers against 1: {best['1 worker'] / best['2 workers']:.2f}x measured "
              f"(target >= 1.6x); load average after: {load()}")
        cpu_ratio = cpus["2 workers"] / cpus["1 worker"]
        print(f"CPU seconds of the work, 2 workers against 1: {cpu_ratio:.2f}; on 2 free cores that bounds "
              f"the speed-up at {2 / cpu_ratio:.2f}x (an estimate, not a measurement)")
        print("\none chunk in this process (times untraced; memory: another run under tracemalloc):\n\n"
              "| cases | wall (s) | per case (ms) | of which building the scenarios (ms) "
              "| peak traced memory (MiB) |\n| --- | --- | --- | --- | --- |")
        for size in (250, 1000, 4000):
            wall, build, peak = chunk_cost(sweep, size)
            per_case, build_per_case = 1000 * wall / size, 1000 * build / size
            print(f"| {size} | {wall:.2f} | {per_case:.2f} | {build_per_case:.2f} | {peak:.1f} |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()

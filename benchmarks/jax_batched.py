"""The batched JAX engine on the CPU: ``python benchmarks/jax_batched.py`` (5-10 minutes on 2 cores).

The row "batched JAX" of ``benchmarks/speed.py``: the Fig. 4 closed loop (``examples/step_response.toml``,
3-DOF, N boats with winds from N directions in [-0.5, 0.5] rad), RK4 at dt = 0.05 s, the heading controller
sampled every step and continuous, summaries only; boat-steps per wall second for N = 1,000 / 10,000 /
100,000 (20 / 5 / 1 simulated seconds), compile time apart (the first call's time less the best).

Each variant runs in its own process (JAX reads its device count and XLA its flags when they start), the
variants one after the other in each round, ``--rounds`` rounds (best of them, ``--repeat`` timed calls a
round):

- ``float64, as before``: the jaxpr compiled as traced (``vectorise=False``), one CPU device: the code
  path before ``_vectorised`` (the baseline);
- ``float64``: through ``_vectorised`` (``vectorise=True``: fdlibm's sin and cos, stacked columns kept
  as columns), one device;
- ``..., 2 devices``: ``JAX_NUM_CPU_DEVICES=2``: the boats split in two, one loop per core;
- ``float32``: ``dtype="float32"``;
- ``float64, as before, fast math``: ``XLA_FLAGS=--xla_cpu_enable_fast_math=true``.

Each row also gives the CPU time over the wall time (the cores the run kept busy) and the largest
difference of the final states from the baseline's.  Wall clock on a shared machine: the load average is
printed at the start, after each round and at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: Boats -> simulated seconds.
SIZES = {1_000: 20.0, 10_000: 5.0, 100_000: 1.0}
DT = 0.05
#: Variant name -> (environment, dtype, compiled through jax_backend._vectorised: ``vectorise``).
VARIANTS = {
    "float64, as before": ({}, "float64", False),
    "float64": ({}, "float64", True),
    "float64, 2 devices": ({"JAX_NUM_CPU_DEVICES": "2"}, "float64", True),
    "float32": ({}, "float32", True),
    "float32, as before": ({}, "float32", False),
    "float32, 2 devices": ({"JAX_NUM_CPU_DEVICES": "2"}, "float32", True),
    "float64, as before, 2 devices": ({"JAX_NUM_CPU_DEVICES": "2"}, "float64", False),
    "float64, as before, fast math": ({"XLA_FLAGS": "--xla_cpu_enable_fast_math=true"}, "float64", False),
}
HERE = Path(__file__).resolve().parent


# ------------------------------------------------------------------------------------------- worker
def worker(variant: str, sizes, repeat: int) -> None:
    """Time ``variant`` (this process's environment is its) and print one JSON line per measurement."""
    sys.path.insert(0, str(HERE))
    from sailsim.control import scenario_controller
    from sailsim.sim import jax_backend
    from speed import fig4_batch

    _, dtype, vectorised = VARIANTS[variant]
    jax_backend._jax()
    for count in sizes:
        t_final = SIZES[count]
        case, control, wind, state0, _ = fig4_batch(count, DT, t_final)
        for name, settings in (("sampled", control), ("continuous", case.control)):
            controller = scenario_controller(settings, None, case.boat, case.environment)

            def run(controller=controller, case=case, state0=state0, t_final=t_final, wind=wind):
                return jax_backend.simulate_batch_jax("3dof", case.boat, state0, t_final=t_final, dt=DT,
                                                      wind=wind, controller=controller, dtype=dtype,
                                                      vectorise=vectorised)

            start = time.perf_counter()
            result = run()
            first = time.perf_counter() - start
            best, cpu = float("inf"), float("inf")
            for _ in range(repeat):
                start, start_cpu = time.perf_counter(), time.process_time()
                run()
                best, cpu = min(best, time.perf_counter() - start), min(cpu, time.process_time() - start_cpu)
            np.save(_final_path(variant, count, name), result.final)
            print(json.dumps(dict(count=count, controller=name, best=best, cpu=cpu, first=first,
                                  devices=len(jax_backend._jax().devices()))), flush=True)


def _final_path(variant: str, count: int, controller: str) -> Path:
    folder = Path(os.environ.get("TMPDIR", "/tmp")) / "sailsim_jax_batched"
    folder.mkdir(exist_ok=True)
    name = variant.replace(", ", "_").replace(" ", "_")
    return folder / f"{name}_{count}_{controller}.npy"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=2, help="timed calls per round")
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)))
    parser.add_argument("--variants", default=";".join(VARIANTS), help="names of VARIANTS, ';'-separated "
                        "(the first is the baseline)")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    if args.worker:
        worker(args.worker, sizes, args.repeat)
        return
    variants = args.variants.split(";")
    print(f"load average {os.getloadavg()[0]:.2f} at the start, {os.cpu_count()} CPUs", flush=True)
    best: dict = {}
    for round_ in range(args.rounds):
        for variant in variants:
            env = {**os.environ, **VARIANTS[variant][0]}
            done = subprocess.run([sys.executable, __file__, "--worker", variant, "--sizes", args.sizes,
                                   "--repeat", str(args.repeat)], env=env, capture_output=True, text=True)
            if done.returncode:
                sys.exit(f"variant {variant!r} failed:\n{done.stderr[-2000:]}")
            for line in done.stdout.splitlines():
                row = json.loads(line)
                key = (variant, row["count"], row["controller"])
                old = best.get(key)
                if old is None or row["best"] < old["best"]:
                    best[key] = {**row, "first": old["first"] if old else row["first"]}
        print(f"round {round_ + 1}: load average {os.getloadavg()[0]:.2f}", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    print("| variant | N | controller | boat-steps / s | x baseline | cores busy | compile (s) | max diff |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for (variant, count, controller), row in best.items():
        steps = count * round(SIZES[count] / DT)
        base = best.get((variants[0], count, controller))
        diff = np.abs(np.load(_final_path(variant, count, controller))
                      - np.load(_final_path(variants[0], count, controller))).max()
        print(f"| {variant} ({row['devices']} device{'s' if row['devices'] > 1 else ''}) | {count:,} | "
              f"{controller} | {steps / row['best']:,.0f} | {base['best'] / row['best']:.2f} | "
              f"{row['cpu'] / row['best']:.2f} | {row['first'] - row['best']:.1f} | {diff:.1e} |")


if __name__ == "__main__":
    main()

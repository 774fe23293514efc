"""The performance table of sailsim's batched paths: ``python benchmarks/run.py`` (2-3 minutes on 2 cores).

One closed-loop case throughout: the paper's Fig. 4 scenario (``examples/step_response.toml``: 3-DOF,
default boat, wind 5 m/s, backstepping heading controller with the optimal sail rule, a heading step).

- single boat: :func:`sailsim.simulate` (scipy ``solve_ivp``, RK45 at the paper's tolerances, continuous
  controller), simulated seconds per wall second, best of 3.  This is the baseline "one solve_ivp per boat";
- batched engine: N copies (winds from N directions in [-0.5, 0.5] rad), RK4 at dt = 0.05 s, the
  continuous controller integrated with the plant, summaries only; boat-steps per wall second, best of 2,
  for N = 1 to 100,000 on NumPy and JAX (the JAX compile time apart, not in the throughput).  The simulated
  time shrinks with N to keep the run short (the row says it); the cost per step does not depend on it;
- peak memory: the NumPy engine's arrays at N = 100,000 (tracemalloc; summaries only, so independent of
  the simulated time: 300 s take the same), and the process's peak resident size at the end;
- paper-method polar: 108 runs of 300 s (5 m/s; 18 true wind angles 10-180 deg x 6 sail angles 15-90 deg;
  the heading controller with k4 = 0, :func:`sailsim.analysis.polar.polar_scenario`) as one batch through
  :func:`sailsim.sim.simulate_scenarios`, and the same with one ``solve_ivp`` per run (3 runs timed, x 36);
- steady-state polar: :func:`sailsim.analysis.equilibrium.steady_polar`, 181 angles x 10 wind speeds,
  best of 3.

Timings are wall clock on a shared machine: the load average is printed with the table.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import resource
import time
import tracemalloc
from pathlib import Path

import numpy as np

from sailsim.analysis.equilibrium import steady_polar
from sailsim.analysis.polar import PolarOptions, polar_scenario
from sailsim.control import scenario_controller
from sailsim.io import load_scenario
from sailsim.physics.frames import wind_velocity
from sailsim.presets import DEFAULT_BOAT
from sailsim.sim import simulate, simulate_batch, simulate_scenarios

SCENARIO = load_scenario(Path(__file__).resolve().parents[1] / "examples" / "step_response.toml")


def on_numpy(scenario):
    """``scenario`` on the NumPy (scipy) engine: the one-boat rows are ``solve_ivp``'s, not the compiled
    engine's that ``"auto"`` picks where JAX is installed (``benchmarks/speed.py`` times both)."""
    return dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, engine="numpy"))
DT = 0.05
#: Boats -> simulated seconds of the batched runs.
SIZES = {1: 100.0, 100: 100.0, 1_000: 20.0, 10_000: 5.0, 100_000: 1.0}
HAVE_JAX = importlib.util.find_spec("jax") is not None


def best(function, repeat: int) -> float:
    """The shortest wall time (s) of ``repeat`` calls of ``function()``."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def batched_run(engine, count: int, t_final: float):
    """A closure running ``count`` boats of the Fig. 4 scenario for ``t_final`` s on ``engine``."""
    wind = wind_velocity(SCENARIO.wind.speed, np.linspace(-0.5, 0.5, count))
    controller = scenario_controller(SCENARIO.control, None, SCENARIO.boat, SCENARIO.environment)
    state0 = np.tile([SCENARIO.initial[name] for name in ("x", "y", "psi", "u", "v", "r")], (count, 1))
    return lambda: engine("3dof", SCENARIO.boat, state0, t_final=t_final, dt=DT, wind=wind,
                          controller=controller, mean_window=DT, mean_columns=("speed",))


def polar_cases(t_final: float = 300.0) -> list:
    options = dataclasses.replace(PolarOptions(), t_final=t_final, window=t_final / 4)
    return [polar_scenario(DEFAULT_BOAT, "3dof", options, 5.0, math.radians(twa), math.radians(sail))
            for twa in range(10, 181, 10) for sail in range(15, 91, 15)]


def main() -> None:
    load = os.getloadavg()
    figures: dict[str, float] = {}
    rows: list[tuple[str, str, str]] = []

    single = best(lambda: simulate(on_numpy(SCENARIO)), 3)
    figures["scipy"] = SCENARIO.t_final / single  # simulated s per wall s, one boat
    rows.append((f"single boat, scipy solve_ivp (RK45, rtol 1e-3), {SCENARIO.t_final:g} s closed loop",
                 f"{figures['scipy']:,.0f} simulated s / s ({single:.2f} s wall)", ""))

    engines = {"numpy": simulate_batch}
    if HAVE_JAX:
        from sailsim.sim.jax_backend import simulate_batch_jax
        engines["jax"] = simulate_batch_jax
    for count, t_final in SIZES.items():
        cells = []
        for name, engine in engines.items():
            run = batched_run(engine, count, t_final)
            compile_time = ""
            if name == "jax":
                first = best(run, 1)
            wall = best(run, 2)
            if name == "jax":
                compile_time = f" (compile {first - wall:.1f} s)"
            figures[f"{name}{count}"] = count * round(t_final / DT) / wall  # boat-steps per wall second
            cells.append(f"{figures[f'{name}{count}']:,.0f}{compile_time}")
        rows.append(
            (f"batched, N = {count:,} ({t_final:g} s), boat-steps / s", *cells, *[""] * (2 - len(cells)))
        )

    tracemalloc.start()
    batched_run(simulate_batch, 100_000, 5 * DT)()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    rows.append(("peak memory, N = 100,000, summaries only (NumPy arrays)", f"{peak / 2**20:,.0f} MiB", ""))

    cases = polar_cases()
    cells = [f"{best(lambda: simulate_scenarios(cases, dt=DT), 1):.2f} s"]
    if HAVE_JAX:
        first = best(lambda: simulate_scenarios(cases, dt=DT, backend="jax"), 1)
        wall = best(lambda: simulate_scenarios(cases, dt=DT, backend="jax"), 1)
        cells.append(f"{wall:.2f} s (compile {first - wall:.1f} s)")
    rows.append(("paper-method polar, 108 runs x 300 s, batched", *cells, *[""] * (2 - len(cells))))
    per_case = best(lambda: [simulate(on_numpy(c)) for c in cases[::36]], 1) / 3
    rows.append(("same polar, one solve_ivp per run (3 timed, x 108)", f"{108 * per_case:.0f} s", ""))

    tws, twa = np.linspace(2.0, 11.0, 10), np.radians(np.arange(181.0))
    rows.append(("steady-state polar, 181 angles x 10 wind speeds",
                 f"{best(lambda: steady_polar(DEFAULT_BOAT, tws, twa), 3):.2f} s", ""))

    per_boat = {name: figures[f"{name}1000"] / figures[f"{name}100000"] for name in engines}
    rows.append(("ratio: NumPy N = 10,000 per-boat throughput / solve_ivp per boat",
                 f"{figures['numpy10000'] * DT / figures['scipy']:.0f}x", ""))
    if HAVE_JAX:
        rows.append(
            ("ratio: JAX / NumPy at N = 10,000", "", f"{figures['jax10000'] / figures['numpy10000']:.1f}x")
        )
    rows.append(("ratio: per-boat cost N = 100,000 / N = 1,000", *(f"{v:.2f}" for v in per_boat.values()),
                 *[""] * (2 - len(per_boat))))
    rows.append(("peak resident memory of this process (all of the above)",
                 f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10:,.0f} MiB", ""))

    device = "not installed"
    if HAVE_JAX:
        import jax
        device = f"{jax.__version__} on {jax.default_backend()}"
    print(
        f"load average {load[0]:.2f} at the start, {os.getloadavg()[0]:.2f} at the end, "
        f"{os.cpu_count()} CPUs; "
        f"JAX {device}"
    )
    print("| measurement | NumPy | JAX |")
    print("| --- | --- | --- |")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()

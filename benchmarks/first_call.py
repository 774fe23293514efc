"""The first compiled call in a new process, with sailsim's traced programs kept (:mod:`sailsim.sim.programs`)
and without (``SAILSIM_PROGRAMS=off``, the baseline): ``python benchmarks/first_call.py``.

Each case runs once in a process of its own to fill JAX's compilation cache and a program store of this
run's (a temporary directory), then in new processes with the store on and off, alternately, three of
each; a process times its first call only (sailsim and JAX imported before it).  Cases: Fig. 4 on the
compiled one-boat engine (100 s), the same with a controller class of the user's own (this script's
:class:`HoldHeading`), the 900 s mission of ``examples/upwind_beat.toml``, 1,000 boats of the
Fig. 4 closed loop on the batched JAX engine (5 s, RK4 at 0.05 s, the controller sampled every step), and
the reset and first step of the Heading environment's 64 boats (``vector_functions``).

A second table: the first call of the one-boat cases (and of the 360 s course in gusts and a tide of
``examples/gusty_course.toml``) on a cold compilation cache (a process's own empty one, store off, as on
a fresh machine), compiled with sailsim's options for the one-boat program
(``sailsim.sim.jax_single.COMPILER_OPTIONS``: XLA's older loop emitter on a CPU) and, the baseline, with
XLA's defaults (its newer emitter), three of each, alternately.  Wall clock on a shared machine: the load
average is printed at the start and the end.
"""

from __future__ import annotations

import dataclasses
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent
EXAMPLES = BENCHMARKS.parent / "examples"
CASES = {
    "fig4": "Fig. 4 closed loop, one boat, 100 s",
    "user": "the same, with a controller class of the user's",
    "mission": "the 900 s mission (upwind_beat.toml), one boat",
    "batch": "Fig. 4 closed loop, 1,000 boats, batched JAX engine, 5 s",
    "env": "Heading environment, 64 boats: reset and one step",
}
COLD = {"fig4": CASES["fig4"], "mission": CASES["mission"],
        "gusty": "the 360 s course in gusts and a tide (gusty_course.toml), one boat"}


class HoldHeading:
    """A user's controller: a PD heading hold at 10 Hz (rad, rad/s), the sail at -0.8 rad."""

    period = 0.1

    def __init__(self, psi_ref: float, kp: float = 1.5, kd: float = 0.5):
        self.psi_ref, self.kp, self.kd = psi_ref, kp, kd

    def init(self, observation):
        return None

    def step(self, state, t, observation):
        from sailsim.control import Command
        from sailsim.physics.frames import wrap_angle

        error = wrap_angle(observation.psi - self.psi_ref)
        return state, Command(-0.8, self.kp * error + self.kd * observation.r)


def first_call(case: str):
    """The function whose first call a child process times."""
    import jax

    from sailsim.io import load_scenario
    from sailsim.sim import jax_single, simulate

    jax_single._jax()  # JAX imported and set up: its import (0.6 to 0.8 s here) is not the call's

    def compiled(scenario):
        return dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, engine="jax"))

    if case == "fig4":
        scenario = compiled(load_scenario(EXAMPLES / "step_response.toml"))
        return lambda: simulate(scenario)
    if case == "user":
        scenario = compiled(load_scenario(EXAMPLES / "step_response.toml"))
        return lambda: simulate(scenario, controller=HoldHeading(0.3))
    if case == "gusty":
        scenario = compiled(load_scenario(EXAMPLES / "gusty_course.toml"))
        return lambda: simulate(scenario)
    if case == "mission":
        scenario = compiled(dataclasses.replace(load_scenario(EXAMPLES / "upwind_beat.toml"), t_final=900.0))
        return lambda: simulate(scenario)
    if case == "batch":
        sys.path.insert(0, str(BENCHMARKS))
        from sailsim.control import scenario_controller
        from sailsim.sim.jax_backend import simulate_batch_jax
        from speed import fig4_batch

        scenario, control, wind, state0, _ = fig4_batch(1000, 0.05, 5.0)
        controller = scenario_controller(control, None, scenario.boat, scenario.environment)
        return lambda: simulate_batch_jax("3dof", scenario.boat, state0, t_final=5.0, dt=0.05, wind=wind,
                                          controller=controller)
    from sailsim.envs.functional import SailFuncEnv, vector_functions

    reset, step = vector_functions(SailFuncEnv("Heading"), 64)
    key = jax.random.PRNGKey(0)

    def reset_and_step():
        state, _ = reset(key)
        return jax.block_until_ready(step(state, jax.numpy.zeros((64, 2)), key))

    return reset_and_step


def child(case: str, options: str, more: int) -> None:
    call = first_call(case)
    if options == "defaults":
        from sailsim.sim import jax_single

        jax_single.COMPILER_OPTIONS = None  # read as the program is made, at the first call
    started = time.perf_counter()
    call()
    first = time.perf_counter() - started
    again = []  # the compiled program's own time: the best of the calls after the first
    for _ in range(more):
        started = time.perf_counter()
        call()
        again.append(time.perf_counter() - started)
    print(first, min(again, default=math.nan))


def timed(case: str, store: str, options: str = "sailsim", cache: str | None = None,
          more: int = 0) -> tuple[float, float]:
    """The first call's wall time (s) in a new process with ``SAILSIM_PROGRAMS=store``, and the best of
    ``more`` calls after it (NaN for none); the one-boat program compiled with ``options`` (``"sailsim"``'s
    or XLA's ``"defaults"``), JAX's compilation cache in ``cache`` (else the default)."""
    env = {**os.environ, "SAILSIM_PROGRAMS": store, **({"SAILSIM_CACHE": cache} if cache else {})}
    done = subprocess.run([sys.executable, __file__, "--child", case, options, str(more)],
                          capture_output=True, text=True, check=True, env=env, timeout=600)
    first, again = done.stdout.split()[-2:]
    return float(first), float(again)


def cold(case: str, options: str) -> tuple[float, float]:
    """:func:`timed` on an empty compilation cache of its own, the store off, with three calls after."""
    with tempfile.TemporaryDirectory() as cache:
        return timed(case, "off", options, cache, more=3)


def main() -> None:
    load = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory() as store:
        for case, title in CASES.items():
            timed(case, store)  # fills JAX's cache and the store
            kept, traced = [], []
            for _ in range(3):
                kept.append(timed(case, store)[0])
                traced.append(timed(case, "off")[0])
            on, off = statistics.median(kept), statistics.median(traced)
            rows.append((title, f"{on:.2f} s", f"{off:.2f} s", f"{off / on:.1f}x"))
    print(f"load average {load[0]:.2f} at the start, {os.getloadavg()[0]:.2f} at the end, "
          f"{os.cpu_count()} CPUs")
    print("| first compiled call in a new process (median of 3) | programs kept | traced (store off) "
          "| ratio |")
    print("| --- | --- | --- | --- |")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    rows = []
    for case, title in COLD.items():
        ours, defaults = [], []
        for _ in range(3):
            ours.append(cold(case, "sailsim"))
            defaults.append(cold(case, "defaults"))
        (on, run_on), (off, run_off) = ([statistics.median(x) for x in zip(*calls)]
                                        for calls in (ours, defaults))
        rows.append((title, f"{on:.2f} s (then {1e3 * run_on:.1f} ms)",
                     f"{off:.2f} s (then {1e3 * run_off:.1f} ms)", f"{off / on:.1f}x"))
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    print("| first compiled call, cold compilation cache (median of 3; then: a later call) "
          "| sailsim's options | XLA's defaults | ratio of first calls |")
    print("| --- | --- | --- | --- |")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        child(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        main()

"""How closely ``sailsim serve`` keeps to the wall clock: the lag of each output behind its due time.

    python benchmarks/serve_pacing.py [--duration 60] [--fast 20]

Runs the Fig. 4 closed loop (3-DOF, the paper's continuous heading controller, 5 m/s of wind) through
:class:`sailsim.serve.Server`, streaming NMEA 0183 to a UDP port on this machine, for ``--duration``
simulated seconds at ``--speed 1`` (as long on the wall clock) and at ``--speed FAST``, on the engine
``[solver] engine = "auto"`` resolves to (the compiled one where JAX is installed), and at ``--speed
FAST`` on the NumPy engine too (the baseline).  Beside them, in the same run: the pacing loop alone (the
same absolute schedule with nothing to compute: the timer's floor) and the simulation alone, unpaced, on
both engines (its cost per 0.1 s step, so the fastest speed this machine keeps up with), after a short
run that compiles (or loads from JAX's persistent cache) the compiled engine's code.  Prints the CPUs
and load average; nothing is asserted.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import math
import os
import time

import numpy as np

from sailsim.analysis.step_response import step_scenario
from sailsim.serve import Server
from sailsim.serve.pacing import Pacer


class RecordingPacer(Pacer):
    """A :class:`Pacer` that keeps every lag (s)."""

    def __init__(self, speed: float):
        super().__init__(speed)
        self.lags: list[float] = []

    def record(self, t: float):
        self.lags.append(self.clock() - self.due(t))
        return super().record(t)


def served(duration: float, speed: float, engine: str = "auto"):
    """``(lags (s), wall-clock seconds, the engine that ran)`` of a served run of ``duration`` simulated
    seconds on ``engine`` (``[solver] engine``)."""
    case = step_scenario(t_final=duration, times=(0.0,), headings=(math.pi / 2,))
    case = dataclasses.replace(case, solver=dataclasses.replace(case.solver, engine=engine))

    async def run():
        async with Server(
            case, nmea=["udp://127.0.0.1:10199"], speed=speed, report=lambda line: None
        ) as server:
            server.pacer = RecordingPacer(speed)
            start = time.perf_counter()
            await server.run()
            wall = time.perf_counter() - start
            return np.array(server.pacer.lags), wall, server.run_state.scenario.solver.engine

    return asyncio.run(run())


def timer_floor(duration: float, speed: float, period: float = 0.1) -> np.ndarray:
    """The lags (s) of the same schedule with nothing to compute."""
    pacer = RecordingPacer(speed)

    async def run():
        pacer.restart()
        for k in range(1, math.floor(duration / period + 1e-9) + 1):
            await asyncio.sleep(max(pacer.due(k * period) - pacer.clock(), 0.0))
            pacer.record(k * period)

    asyncio.run(run())
    return np.array(pacer.lags)


def row(name: str, lags: np.ndarray, wall: float | None = None) -> str:
    ms = 1e3 * lags
    wall_text = "" if wall is None else f"{wall:8.1f}"
    return (
        f"{name:<34} {len(lags):7d} {ms.mean():9.2f} {np.percentile(ms, 99):9.2f} {ms.max():9.2f} "
        f"{np.sum(ms > 50.0):8d} {ms[-1]:9.2f} {wall_text}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds of each run (60)")
    parser.add_argument("--fast", type=float, default=20.0, help="the fast run's speed (20)")
    args = parser.parse_args()
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the start")
    _, wall, engine = served(2.0, math.inf)
    print(f"a 2 s run on the {engine} engine, compiling its code (or loading it): {wall:.2f} s")
    for requested in ("numpy", "auto"):
        _, alone, engine = served(args.duration, math.inf, requested)
        step = alone / (args.duration / 0.1)
        print(
            f"simulation alone, unpaced, {engine} engine: {args.duration:g} s simulated in {alone:.2f} s, "
            f"{1e3 * step:.2f} ms per 0.1 s step: it keeps up to about {0.1 / step:.0f}x real time"
        )
    print(
        f"{'':34} {'outputs':>7} {'mean ms':>9} {'p99 ms':>9} {'worst ms':>9} {'> 50 ms':>8} {'last ms':>9} "
        f"{'wall s':>8}"
    )
    print(row("pacing alone, --speed 1", timer_floor(args.duration, 1.0)))
    lags, wall, engine = served(args.duration, 1.0)
    print(row(f"served, --speed 1, {engine}", lags, wall))
    print(row(f"pacing alone, --speed {args.fast:g}", timer_floor(args.duration, args.fast)))
    for requested in ("numpy", "auto"):
        lags, wall, engine = served(args.duration, args.fast, requested)
        print(row(f"served, --speed {args.fast:g}, {engine}", lags, wall))
    print(
        f"load average {os.getloadavg()[0]:.2f} at the end; lag: how late (wall clock) each 10 Hz output "
        "went out after its due time start + t / speed; 'last': the run's end"
    )


if __name__ == "__main__":
    main()

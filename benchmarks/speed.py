"""Where users wait: ``python benchmarks/speed.py`` prints each row beside its baseline, measured in this run.

- one boat, the Fig. 4 closed loop (``examples/step_response.toml``, RK45 at the paper's tolerances, the
  continuous controller): the NumPy engine (its straight-line code, :mod:`sailsim.sim.straight`, beside
  the generic array code it replaces) and the compiled JAX engine (its first call, compile included,
  apart), simulated seconds per wall second;
- a 900 s mission (``examples/upwind_beat.toml`` run for 900 s), the same two engines;
- a 360 s course in gusts and a tide (``examples/gusty_course.toml``: the wind's series and the tide traced
  with the loop), the same two engines;
- the batched NumPy engine at N = 10,000 (RK4, dt = 0.05 s, the heading controller sampled every step)
  against the naive hand-vectorised loop of ``benchmarks/naive.py`` (the same physics and step: it gives
  the engine's numbers), boat-steps per second;
- ``sailsim sweep`` end to end: 2,000 closed-loop cases of 100 s (10 Hz heading control, optimal sail,
  winds from 2,000 directions), RK4 at dt = 0.1 s, against the naive loop with the same boats and step;
- the batched JAX engine at N = 10,000 over 25 s (5 million boat-steps, compiled through its jaxpr
  rewrite by default: ``jax_backend.VECTORISE_FROM``), its first call apart (a run, and its compilation
  or its reading from the caches), the controller sampled and continuous, beside the same run compiled
  as traced (``vectorise=False``);
- ``--animate``: 200 frames of the triangle of ``examples/triangle.toml``;
- the test suite (the README's command, ``python -m pytest``, in a child process): on a cold cache (a new
  ``SAILSIM_CACHE``, as on a fresh machine: JAX compiles every program of the tests), again on the cache
  that run filled, and cold once more after the baseline, wall and CPU seconds (the CPU of every process
  of the run); beside it, its baseline: the suite when issue 14 set the row (:data:`SUITE_BASELINE`,
  80 to 130 s then), taken from git into a temporary directory and run cold as the README of then said
  (``python -m pytest``, one process) with this environment's packages and that commit's sailsim; and
  the machine's speed in the same run, a pure-Python loop (:func:`probe`), as a shared machine's speed
  varies some fourfold.  ``--no-tests`` leaves the row out (it takes 15 to 20 minutes, half of them the
  baseline's); ``--tests-only`` prints it alone.

Wall clock on a shared machine: the load average is printed at the start and the end.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import naive  # noqa: E402
from sailsim.analysis.sweep import load_sweep, run_sweep  # noqa: E402
from sailsim.animate import animate  # noqa: E402
from sailsim.control import scenario_controller  # noqa: E402
from sailsim.io import load_scenario  # noqa: E402
from sailsim.physics.frames import wind_velocity  # noqa: E402
from sailsim.sim import simulate, simulate_batch  # noqa: E402
from sailsim.sim.single import Run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
HAVE_JAX = importlib.util.find_spec("jax") is not None


def wall(function, repeat: int = 1) -> float:
    """The shortest wall time (s) of ``repeat`` calls."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def on(engine: str, scenario):
    return dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, engine=engine))


def generic(scenario) -> None:
    """The NumPy path as it was before its straight-line code: the loop's generic array code."""
    run = Run(on("numpy", scenario))
    run.straight = run.loop
    run.advance(scenario.t_final)


def one_boat(rows: list, name: str, scenario) -> None:
    numpy = wall(lambda: simulate(on("numpy", scenario)), 2)
    before = wall(lambda: generic(scenario))
    cells = [f"{scenario.t_final / numpy:,.0f} simulated s / s ({numpy:.2f} s); the generic array code "
             f"{scenario.t_final / before:,.0f} ({before:.2f} s): {before / numpy:.1f}x"]
    if HAVE_JAX:
        first = wall(lambda: simulate(on("jax", scenario)))
        compiled = wall(lambda: simulate(on("jax", scenario)), 3)
        cells.append(
            f"{scenario.t_final / compiled:,.0f} simulated s / s ({compiled:.3f} s; first call "
            f"{first:.1f} s); {numpy / compiled:.0f}x NumPy"
        )
    rows.append((name, *cells))


def fig4_batch(count: int, dt: float, t_final: float):
    case = load_scenario(EXAMPLES / "step_response.toml")
    control = dataclasses.replace(case.control, sampling=1.0 / dt)
    wind = wind_velocity(case.wind.speed, np.linspace(-0.5, 0.5, count))
    state0 = np.tile([case.initial[n] for n in ("x", "y", "psi", "u", "v", "r")], (count, 1))
    reference = control.reference
    return case, control, wind, state0, lambda t: reference.headings[int(t >= reference.times[1])]


def batched(rows: list, count: int = 10_000, dt: float = 0.05, t_final: float = 1.0) -> None:
    case, control, wind, state0, reference = fig4_batch(count, dt, t_final)
    sampled = scenario_controller(control, None, case.boat, case.environment)
    steps = count * round(t_final / dt)
    engine = wall(
        lambda: simulate_batch(
            "3dof", case.boat, state0, t_final=t_final, dt=dt, wind=wind, controller=sampled
        ),
        2,
    )
    loop = wall(
        lambda: naive.run(
            state0,
            wind,
            t_final,
            dt,
            reference,
            (control.k1, control.k2, control.k3, control.k4),
            case.boat,
            case.environment,
        ),
        2,
    )
    rows.append(
        (
            f"batched NumPy, N = {count:,}, RK4 at {dt:g} s, boat-steps / s",
            f"{steps / engine:,.0f}",
            f"naive loop {steps / loop:,.0f}; engine / naive {loop / engine:.2f}x",
        )
    )
    if HAVE_JAX:
        from sailsim.sim.jax_backend import simulate_batch_jax

        continuous = scenario_controller(case.control, None, case.boat, case.environment)
        cells, baselines, long = [], [], 25.0
        for name, controller in (("sampled", sampled), ("continuous", continuous)):
            for vectorise, out in ((None, cells), (False, baselines)):

                def run(controller=controller, vectorise=vectorise):
                    simulate_batch_jax("3dof", case.boat, state0, t_final=long, dt=dt, wind=wind,
                                       controller=controller, vectorise=vectorise)

                first = wall(run)
                best = wall(run, 2)
                out.append(f"{name} {count * round(long / dt) / best:,.0f} (first call {first:.1f} s)")
        rows.append((f"batched JAX, N = {count:,}, {long:g} s, boat-steps / s", "; ".join(cells),
                     "compiled as traced: " + "; ".join(baselines)))


def sweep(rows: list, count: int = 2000, dt: float = 0.1) -> None:
    with tempfile.TemporaryDirectory() as folder:
        base = (
            (EXAMPLES / "step_response.toml")
            .read_text()
            .replace('sampling = "continuous"', "sampling = 10.0")
        )
        Path(folder, "base.toml").write_text(base)
        Path(folder, "sweep.toml").write_text(
            f'base = "base.toml"\ndt = {dt}\n[[axis]]\nfield = "wind.direction"\n'
            f"start = -0.5\nstop = 0.5\nnum = {count}\n"
        )
        start = time.perf_counter()
        report = run_sweep(load_sweep(Path(folder, "sweep.toml")), Path(folder, "out"))
        end_to_end = time.perf_counter() - start
    case, control, wind, state0, reference = fig4_batch(count, dt, 100.0)
    loop = wall(
        lambda: naive.run(
            state0,
            wind,
            100.0,
            dt,
            reference,
            (control.k1, control.k2, control.k3, control.k4),
            case.boat,
            case.environment,
        )
    )
    steps = count * round(100.0 / dt)
    rows.append(
        (
            f"sailsim sweep, {count:,} closed-loop cases of 100 s at dt = {dt:g} s, end to end, "
            "boat-steps / s",
            f"{steps / end_to_end:,.0f} ({end_to_end:.1f} s, {report.batched} batched)",
            f"naive loop {steps / loop:,.0f}; sweep / naive {loop / end_to_end:.2f}x",
        )
    )


def animation(rows: list) -> None:
    result = simulate(on("numpy", load_scenario(EXAMPLES / "triangle.toml")))
    with tempfile.TemporaryDirectory() as folder:
        seconds = wall(lambda: animate(result, Path(folder, "triangle.gif"), max_frames=200))
    rows.append(("--animate, 200 frames (GIF)", f"{seconds:.1f} s", ""))


#: :func:`probe` on the project's 2-core machine at its fastest measured (s).
FASTEST_PROBE = 0.19


def probe() -> float:
    """The shortest of 3 wall times (s) of a pure-Python loop of 5 million multiplications and additions:
    the machine's speed for Python (:data:`FASTEST_PROBE` at its best)."""
    return wall(lambda: sum(i * i for i in range(5_000_000)), 3)


#: The longest a run of the test suite may take (s): a hung run is stopped and said so.
SUITE_TIMEOUT = 1800.0

#: The tests as they were when the work on issue 14 began: the parent of its first commit (3884ae7), 178 test
#: functions, run by its README's command ``python -m pytest`` (the issue gave 80 to 130 s for the suite of
#: about then, and set the target under 60 s).
SUITE_BASELINE = "b259bf69a6a0be2e60eb6730f7c69476f94fc755"


def suite_run(cache: str, tree: Path = ROOT, source: Path | None = None) -> tuple[float, float, str]:
    """Wall and CPU seconds of one ``python -m pytest`` in ``tree`` with ``SAILSIM_CACHE=cache`` (and
    ``source`` first on ``sys.path``: another tree's sailsim), and its outcome (``639 passed``, with the
    failures' count if any)."""
    environment = {**os.environ, "SAILSIM_CACHE": cache}
    if source is not None:
        environment["PYTHONPATH"] = os.pathsep.join(filter(None, (str(source), os.environ.get("PYTHONPATH"))))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "pytest"], cwd=tree, capture_output=True, text=True,
                              env=environment, timeout=SUITE_TIMEOUT)
        last = done.stdout.splitlines()[-1] if done.stdout else ""
        counts = ", ".join(re.findall(r"(\d+ (?:passed|failed|errors?))\b", last))
        outcome = counts or f"exit status {done.returncode}"
    except subprocess.TimeoutExpired:
        outcome = f"stopped after {SUITE_TIMEOUT:.0f} s"
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return seconds, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, outcome


def baseline_run(folder: str) -> tuple[float, float, str] | str:
    """:func:`suite_run` of the :data:`SUITE_BASELINE` commit's files (from git, into ``folder``) on a cold
    cache; or why it cannot run (no git, a clone without that commit)."""
    tree = Path(folder, "baseline")
    try:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=zip", SUITE_BASELINE],
                                 capture_output=True, check=True, timeout=120).stdout
        zipfile.ZipFile(io.BytesIO(archive)).extractall(tree)
    except (OSError, subprocess.SubprocessError, zipfile.BadZipFile) as error:
        said = (getattr(error, "stderr", None) or b"").decode(errors="replace").strip().splitlines()
        return f"not run: the files of commit {SUITE_BASELINE[:7]} from git: {said[-1] if said else error}"
    return suite_run(os.path.join(folder, "cache"), tree, tree / "src")


def suite(rows: list) -> None:
    if importlib.util.find_spec("pytest") is None or not (ROOT / "tests").is_dir():
        rows.append(("test suite, python -m pytest", "not run: install the test extra, in a checkout", ""))
        return
    speed = probe()
    with tempfile.TemporaryDirectory() as cache:
        cold, warm = suite_run(cache), suite_run(cache)
    with tempfile.TemporaryDirectory() as folder:
        baseline = baseline_run(folder)
    with tempfile.TemporaryDirectory() as cache:
        again = suite_run(cache)  # cold again: the two bracket the baseline's minutes
    if isinstance(baseline, str):
        against = baseline
    else:
        against = (f"cold {baseline[0]:.0f} s (CPU {baseline[1]:.0f} s; {baseline[2]}); its time / this "
                   f"suite's cold (the mean of the two) {2 * baseline[0] / (cold[0] + again[0]):.1f}x")
    after = probe()
    rows.append((
        "test suite, python -m pytest, cold (a new cache), warm, and cold again after the baseline",
        f"cold {cold[0]:.0f} s (CPU {cold[1]:.0f} s; {cold[2]}); warm {warm[0]:.0f} s (CPU {warm[1]:.0f} s; "
        f"{warm[2]}); cold {again[0]:.0f} s (CPU {again[1]:.0f} s; {again[2]})",
        f"the suite of {SUITE_BASELINE[:7]} (issue 14's row: 80 to 130 s), {against}; the machine: a "
        f"pure-Python loop in {speed:.2f} s before, {after:.2f} s after ({FASTEST_PROBE} s at its fastest "
        f"measured), {os.cpu_count()} CPUs",
    ))


def main() -> None:
    load = os.getloadavg()
    rows: list = []
    options = sys.argv[1:]
    if "--tests-only" not in options:
        one_boat(
            rows,
            "one boat, Fig. 4 closed loop, RK45 (rtol 1e-3), 100 s",
            load_scenario(EXAMPLES / "step_response.toml"),
        )
        beat = dataclasses.replace(load_scenario(EXAMPLES / "upwind_beat.toml"), t_final=900.0)
        one_boat(rows, "a 900 s mission (upwind_beat.toml)", beat)
        one_boat(rows, "a 360 s course in gusts and a tide (gusty_course.toml)",
                 load_scenario(EXAMPLES / "gusty_course.toml"))
        batched(rows)
        sweep(rows)
        animation(rows)
    if "--no-tests" not in options:
        suite(rows)
    jax = "not installed"
    if HAVE_JAX:
        import jax as jax_module

        jax = f"{jax_module.__version__} on {jax_module.default_backend()}"
    print(
        f"load average {load[0]:.2f} at the start, {os.getloadavg()[0]:.2f} at the end, "
        f"{os.cpu_count()} CPUs; JAX {jax}"
    )
    print("| measurement | NumPy (or the row's figure) | JAX, or the baseline |")
    print("| --- | --- | --- |")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()

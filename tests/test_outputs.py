"""Nothing computed is lost, no output is mixed (issue 16, class 5): rows kept on Ctrl-C, runs too large
for memory refused up front, one run's files per output directory, inputs never overwritten, a full disk
named, a Ctrl-C at any moment one line, no NumPy warning before the error line."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from conftest import children_sigint
from sailsim.cli import main
from sailsim.cli.output import MANIFEST
from sailsim.io import InputError, scenario_from_dict
from sailsim.sim.core import Loop
from sailsim.sim.straight import StraightLoop

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BEAM_REACH = (EXAMPLES / "beam_reach.toml").read_text()


def short_reach(folder: Path, t_final: float = 10.0, name: str = "reach.toml", engine: str = "auto",
                surge: str = "1.0") -> Path:
    """The example beam reach (rows every 0.5 s) run for ``t_final`` (s) on ``engine`` from a surge of
    ``surge`` (m/s, as written in the file)."""
    path = folder / name
    text = BEAM_REACH.replace("t_final = 100.0", f"t_final = {t_final}")
    text = text.replace("\nu = 1.0 ", f"\nu = {surge} ")
    path.write_text(text + f'\n[solver]\nengine = "{engine}"\n')
    return path


def cpu_seconds(pid: int) -> float | None:
    """The CPU time (user and system, s) process ``pid`` has used, from Linux's /proc; None elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wait_for_the_run(process: subprocess.Popen, out: Path, margin: float = 0.5) -> None:
    """Until ``sailsim simulate`` in ``process`` has made its output directory ``out`` (its scenario read,
    the integration next), then until it has used 0.1 s more of CPU (setting up the run and its first
    step take some 0.015 s), whatever the load, or ``margin`` seconds where the CPU time is not known:
    the signal sent then finds the run running."""
    deadline = time.monotonic() + 120
    while not out.is_dir() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert out.is_dir(), "the run never started"
    start = cpu_seconds(process.pid)
    if start is None:
        time.sleep(margin)
        return
    while (cpu_seconds(process.pid) or math.inf) < start + 0.1 and time.monotonic() < deadline:
        time.sleep(0.01)


def started(arguments: list[str], sigint, **options) -> subprocess.Popen:
    """``Popen(arguments)``, the child's SIGINT ignored or not (:func:`conftest.children_sigint`)."""
    with children_sigint(sigint):
        return subprocess.Popen(arguments, **options)


def simulating(scenario: Path, out: Path) -> list[str]:
    """The command line of ``sailsim simulate scenario --out out`` in this Python."""
    return [sys.executable, "-m", "sailsim", "simulate", str(scenario), "--out", str(out)]


def rows_of(path: Path) -> list[list[str]]:
    with path.open() as handle:
        return list(csv.reader(handle))[1:]


def test_an_interrupted_run_writes_the_rows_computed_before(tmp_path, monkeypatch, capsys):
    """A Ctrl-C in the middle of the integration (raised here from the right-hand side at t = 12 s): exit
    130, one line, and the trajectory up to there on disk with the resolved scenario."""
    for loop in (Loop, StraightLoop):  # the generic and the straight-line code of the scipy path
        derivative = loop.derivative

        def interrupted(self, t, y, hold, derivative=derivative):
            if t > 12.0:
                raise KeyboardInterrupt
            return derivative(self, t, y, hold)

        monkeypatch.setattr(loop, "derivative", interrupted)
    scenario = short_reach(tmp_path, t_final=60.0)
    assert main(["simulate", str(scenario), "--out", str(tmp_path / "out")]) == 130
    err = capsys.readouterr().err.strip()
    rows = rows_of(tmp_path / "out" / "trajectory.csv")
    assert "\n" not in err and "interrupted at t = " in err and f"the {len(rows)} rows" in err
    times = [float(row[0]) for row in rows]
    assert times == [0.5 * k for k in range(len(times))] and 10.0 <= times[-1] <= 12.0
    assert (tmp_path / "out" / "scenario.toml").is_file()


@pytest.mark.parametrize("delay", [0.3, "running"])
def test_a_ctrl_c_at_any_moment_is_one_line(tmp_path, delay):
    """SIGINT while sailsim imports NumPy and SciPy (held until they are done), runs: one line and exit
    130, never a traceback.  (Within Python's own start-up, the first 50 ms or so, before any line of
    sailsim runs, Python prints its traceback of the interrupted start-up: that is out of sailsim's
    reach.)  A fixed 1 s was a third moment: on a loaded machine still in the imports (as 0.3 s), on an
    idle one in the run (as "running"); between, while it reads its file, the interrupt takes the same
    way out as in the imports (main's handler)."""
    scenario = short_reach(tmp_path, t_final=1e5, engine="numpy")  # hours
    process = started(simulating(scenario, tmp_path / "out"), signal.default_int_handler,
                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if delay == "running":
        wait_for_the_run(process, tmp_path / "out")
    else:
        time.sleep(delay)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130 and err.count("\n") == 1 and "interrupted" in err, err


def test_a_run_started_with_sigint_ignored_ignores_it_in_the_imports_and_the_run(tmp_path):
    """A shell's background job starts with SIGINT ignored: a SIGINT while it imports (0.3 s) and one while
    it runs leave it running; a SIGTERM then stops it as always (one line, exit 130, its rows kept)."""
    scenario = short_reach(tmp_path, t_final=1e5, engine="numpy")
    out = tmp_path / "out"
    process = started(simulating(scenario, out), signal.SIG_IGN, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)
    process.send_signal(signal.SIGINT)
    wait_for_the_run(process, out)
    process.send_signal(signal.SIGINT)
    wait_for_the_run(process, out)  # 0.1 s more of CPU: still running
    assert process.poll() is None
    process.terminate()
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130 and err.count("\n") == 1 and "interrupted at t = " in err, err
    assert len(rows_of(out / "trajectory.csv")) >= 1


def test_a_sigterm_keeps_the_rows_too(tmp_path):
    scenario = short_reach(tmp_path, t_final=1e5, engine="numpy")
    out = tmp_path / "out"
    process = subprocess.Popen(simulating(scenario, out), stderr=subprocess.PIPE, text=True)
    wait_for_the_run(process, out)
    process.terminate()
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130 and err.count("\n") == 1, err
    assert "interrupted at t = " in err and len(rows_of(out / "trajectory.csv")) >= 1


def test_an_output_too_large_for_memory_is_refused_up_front(tmp_path, capsys):
    """t_final = 1e9 s with rows every 1e-9 s: the library names the field and the size; the command
    exits 2 with that line before it creates anything."""
    with pytest.raises(InputError) as error:
        scenario_from_dict({"boat": {"preset": "default"}, "t_final": 1e9, "output_dt": 1e-9})
    assert error.value.field == "output_dt" and error.value.value == 1e-9
    assert "would need" in str(error.value) and "of memory is available" in str(error.value)
    path = tmp_path / "huge.toml"
    path.write_text('t_final = 1e9\noutput_dt = 1e-9\n[boat]\npreset = "default"\n')
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"sailsim: error: {path}: field 'output_dt' = 1e-09")
    assert "PiB" in err and not (tmp_path / "out").exists()
    assert main(["polar", "--twa-step-deg", "1e-9", "--out", str(tmp_path / "polar")]) == 2
    err = capsys.readouterr().err.strip()
    assert "'--twa-step-deg' = 1e-09" in err and "would need" in err and not (tmp_path / "polar").exists()


def test_an_output_directory_holds_one_runs_files(tmp_path, capsys):
    """A run with --plot, then one without: the old track.png is gone (it was not of this run), a file the
    user put there stays, and the manifest lists what the last run wrote."""
    scenario, out = short_reach(tmp_path), tmp_path / "out"
    assert main(["simulate", str(scenario), "--out", str(out), "--plot"]) == 0
    (out / "notes.txt").write_text("mine")
    assert (out / "track.png").is_file()
    assert main(["simulate", str(scenario), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted([MANIFEST, "notes.txt", "scenario.toml",
                                                            "trajectory.csv"])
    assert (out / MANIFEST).read_text().split() == ["scenario.toml", "trajectory.csv"]
    # a step response into the same directory: the simulation's files go, the user's stay
    assert main(["step-response", "--t-final", "5", "--times", "0", "--headings-deg", "10", "--out",
                 str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted([MANIFEST, "notes.txt", "step_response.csv",
                                                            "step_response.png", "step_response.toml"])


def test_out_dot_never_overwrites_the_input_scenario(tmp_path, monkeypatch, capsys):
    scenario = short_reach(tmp_path, name="scenario.toml")
    text = scenario.read_text()
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "scenario.toml", "--out", "."]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'--out' = '.'" in err and "scenario.toml" in err
    assert scenario.read_text() == text and not (tmp_path / "trajectory.csv").exists()
    (tmp_path / "file").write_text("")
    assert main(["simulate", "scenario.toml", "--out", "file"]) == 2
    assert "a directory (it is a file)" in capsys.readouterr().err


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
def test_a_full_disk_names_the_file(tmp_path, capsys):
    """trajectory.csv on a full device (Linux's /dev/full: every write fails with ENOSPC)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "trajectory.csv").symlink_to("/dev/full")
    assert main(["simulate", str(short_reach(tmp_path)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"sailsim: error: {out / 'trajectory.csv'}: No space left on device"


def test_no_numpy_warning_precedes_the_error_line(tmp_path, capfd):
    """A run whose state overflows (a surge of 1e200 m/s): NumPy's overflow warnings are not printed,
    the one line is.  In this process, with every warning recorded, not only the first of each place
    (Python's default filter, what ``python -m sailsim`` would print); stderr at the file descriptor."""
    scenario = short_reach(tmp_path, engine="numpy", surge="1e200")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        status = main(["simulate", str(scenario), "--out", str(tmp_path / "out")])
    err = capfd.readouterr().err
    assert status == 1 and err.count("\n") == 1, err
    assert "run failed" in err and "Warning" not in err and caught == []


def test_animate_works_without_a_mission(tmp_path, capsys):
    """The beam reach has no [mission]: the animation frames the track alone."""
    out = tmp_path / "out"
    assert main(["simulate", str(short_reach(tmp_path, t_final=5.0)), "--out", str(out), "--animate",
                 "gif"]) == 0
    assert (out / "animation.gif").stat().st_size > 1000
    assert (out / MANIFEST).read_text().split() == ["scenario.toml", "trajectory.csv", "animation.gif"]

"""``sailsim sweep``: cases from axes, batched and single-boat runs, resuming after an interruption,
refusing a changed sweep, and one-line errors for bad sweep files."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from sailsim.analysis.sweep import case_scenario, load_sweep, run_sweep
from sailsim.cli import main
from sailsim.io import InputError
from sailsim.sim import simulate

BASE = """
t_final = 6.0
[boat]
preset = "default"
[wind]
speed = 5.0
direction = 0.0
[initial]
psi = 1.0
u = 1.0
[control]
mode = "heading"
sampling = 10.0
[control.reference]
times = [0.0, 4.0]
headings = [1.5, 1.0]
"""

AXES = """
[[axis]]
field = "control.sampling"
values = [10.0, 3.0]
[[axis]]
field = "wind.direction"
start = -0.3
stop = 0.3
num = 3
[[axis]]
field = "control.k1"
low = 2.0
high = 6.0
num = 2
seed = 7
"""


def write_sweep(folder: Path, axes: str = AXES, header: str = 'base = "base.toml"\n') -> Path:
    (folder / "base.toml").write_text(BASE)
    path = folder / "sweep.toml"
    path.write_text(header + axes)
    return path


def rows(path: Path) -> list[dict[str, str]]:
    with path.open() as handle:
        return list(csv.DictReader(handle))


class Interrupt(Exception):
    """Raised by the progress hook: a crash after the first chunk."""


def test_an_interrupted_sweep_resumed_writes_the_file_of_an_uninterrupted_one(tmp_path):
    """12 cases in chunks of 5: those sampled at 3 Hz (a period not a multiple of dt) run one by one with
    simulate(), the others batched.  A run
    cut after its first chunk, with half a row of the next written before the crash, then resumed, gives
    the uninterrupted run's results.csv byte for byte."""
    sweep = load_sweep(write_sweep(tmp_path))
    whole = run_sweep(sweep, tmp_path / "whole", chunk_size=5)
    assert (whole.cases, whole.chunks, whole.skipped, whole.batched, whole.failed) == (12, 3, 0, 6, 0)
    assert whole.single == {"the controller's period 0.333333 s is not a multiple of dt = 0.05 s": 6}

    def crash(done, total):
        if done:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_sweep(sweep, tmp_path / "cut", chunk_size=5, progress=crash)
    results = tmp_path / "cut" / "results.csv"
    assert len(rows(results)) == 5
    with results.open("a") as handle:
        handle.write("5,10.0,0.0,")  # the crash came in the middle of the next chunk's rows
    resumed = run_sweep(sweep, tmp_path / "cut")
    assert (resumed.skipped, resumed.batched, sum(resumed.single.values())) == (1, 1, 6)
    assert results.read_bytes() == (tmp_path / "whole" / "results.csv").read_bytes()
    assert run_sweep(sweep, tmp_path / "cut").skipped == 3  # all done: nothing runs again

    table = rows(results)
    assert list(table[0]) == [
        "case",
        "control.sampling",
        "wind.direction",
        "control.k1",
        "final_speed",
        "mean_speed",
        "final_heading_error",
        "success",
    ]
    assert [r["case"] for r in table] == [str(i) for i in range(12)]
    assert [float(r["wind.direction"]) for r in table[:6]] == [-0.3, -0.3, 0.0, 0.0, 0.3, 0.3]
    assert all(r["success"] == "1" for r in table)
    # a batched row against simulate() of its case (RK45 at the scenario's rtol 1e-3): the same run
    scenario, values = case_scenario(sweep, 2)
    assert values[:2] == [10.0, 0.0]
    single = simulate(scenario)
    assert float(table[2]["final_speed"]) == pytest.approx(single["speed"][-1], rel=2e-3)
    error = math.remainder(single["psi"][-1] - 1.0, 2 * math.pi)
    assert float(table[2]["final_heading_error"]) == pytest.approx(error, abs=2e-3)


def test_a_changed_sweep_or_chunk_size_is_refused_on_resume(tmp_path):
    path = write_sweep(tmp_path, '[[axis]]\nfield = "control.k1"\nvalues = [3.0, 4.0]\n')
    run_sweep(load_sweep(path), tmp_path / "out", chunk_size=1)
    with pytest.raises(InputError, match="field 'chunk_size' = 2: expected 1"):
        run_sweep(load_sweep(path), tmp_path / "out", chunk_size=2)
    path.write_text('base = "base.toml"\n[[axis]]\nfield = "control.k1"\nvalues = [3.0, 5.0]\n')
    with pytest.raises(InputError, match="holds the results of another sweep"):
        run_sweep(load_sweep(path), tmp_path / "out")


def test_the_default_chunks_are_bigger_in_this_process_than_on_a_cluster(tmp_path):
    """Few big batches run faster here; several chunks a worker balance a cluster (docs/sweeps.md)."""
    from sailsim.analysis.sweep import DEFAULT_CHUNK_SIZE, DEFAULT_TASK_CHUNK_SIZE, _start

    sweep = load_sweep(write_sweep(tmp_path, '[[axis]]\nfield = "control.k1"\nvalues = [3.0, 4.0]\n'))
    for name in ("here", "there"):
        (tmp_path / name).mkdir()
    assert _start(sweep, tmp_path / "here", None, None, False)["chunk_size"] == DEFAULT_CHUNK_SIZE == 5000
    assert _start(sweep, tmp_path / "there", None, None, True)["chunk_size"] == DEFAULT_TASK_CHUNK_SIZE
    assert DEFAULT_TASK_CHUNK_SIZE == 1000
    assert _start(sweep, tmp_path / "here", None, None, True)["chunk_size"] == 5000  # resumed: its own


@pytest.mark.parametrize(
    "axes, message",
    [
        (
            '[[axis]]\nfield = "wind.speed"\nvalues = [3.0, -1.0]\n',
            "sweep.toml: field 'wind.speed' = -1.0: expected a finite number >= 0 (m/s)",
        ),
        (
            '[[axis]]\nfield = "boat.hull.m11"\nstart = 30.0\nstop = -10.0\nnum = 3\n',
            "sweep.toml: field 'boat.hull.m11' = -10.0: expected a finite number > 0 (kg)",
        ),
        ('[[axis]]\nfield = "wind.sped"\nvalues = [3.0]\n', "sweep.toml: unknown key 'wind.sped'"),
        ('[[axis]]\nfield = "initial.phi"\nvalues = [0.1]\n', "sweep.toml: unknown key 'initial.phi'"),
        ('[[axis]]\nfield = "wind.speed.gust"\nvalues = [3.0]\n', "'wind.speed' is not a table"),
        (
            '[[axis]]\nfield = "control.k1"\nlow = 1.0\nhigh = 2.0\nnum = 3\n',
            "field 'axis[0].seed' = missing",
        ),
        (
            '[[axis]]\nfield = "control.k1"\nvalues = []\n',
            "field 'axis[0].values' = []: expected a non-empty array",
        ),
        (
            '[[axis]]\nfield = "control.k1"\nvalues = [1.0]\n'
            '[[axis]]\nfield = "control.k1"\nvalues = [2.0]\n',
            "field 'axis[1].field' = 'control.k1'",
        ),
        ("", "field 'axis' = missing: expected one or more [[axis]] tables"),
    ],
)
def test_bad_sweep_input_is_one_line_naming_file_field_value_and_unit(tmp_path, capsys, axes, message):
    path = write_sweep(tmp_path, axes)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("sailsim: error: ") and message in err
    assert not (tmp_path / "out").exists()


def test_a_bad_base_is_named_by_its_own_file(tmp_path):
    path = write_sweep(tmp_path, '[[axis]]\nfield = "control.k1"\nvalues = [3.0]\n')
    (tmp_path / "base.toml").write_text(BASE.replace("speed = 5.0", "speed = -5.0"))
    with pytest.raises(InputError, match=r"base.toml: field 'wind.speed' = -5.0"):
        load_sweep(path)
    path.write_text('base = "missing.toml"\n[[axis]]\nfield = "control.k1"\nvalues = [3.0]\n')
    with pytest.raises(InputError, match="field 'base' = 'missing.toml'"):
        load_sweep(path)


def test_numpy_and_jax_backends_agree(tmp_path, capsys):
    """Two chunks of 3 (the compiled run reused), per-boat gains and winds: the same figures to 1e-9."""
    pytest.importorskip("jax")
    axes = '[[axis]]\nfield = "wind.direction"\nvalues = [-0.4, 0.4]\n' \
           '[[axis]]\nfield = "control.k2"\nvalues = [1.0, 1.4, 2.0]\n'
    path = write_sweep(tmp_path, axes)
    for backend in ("numpy", "jax"):
        assert main(["sweep", str(path), "--out", str(tmp_path / backend), "--backend", backend,
                     "--chunk-size", "3"]) == 0
    assert "6 cases in 2 chunks; run now: 6 batched (RK4, dt = 0.05 s)" in capsys.readouterr().out
    numpy_rows, jax_rows = rows(tmp_path / "numpy" / "results.csv"), rows(tmp_path / "jax" / "results.csv")
    for a, b in zip(numpy_rows, jax_rows, strict=True):
        assert a.keys() == b.keys() and a["success"] == b["success"] == "1"
        np.testing.assert_allclose([float(b[k]) for k in list(b)[1:-1]], [float(a[k]) for k in list(a)[1:-1]],
                                   rtol=1e-9, atol=1e-12)


def test_a_chunk_reads_the_unswept_parts_once_and_every_swept_field_as_a_file_does(tmp_path):
    """The cases of a chunk share the scenario parts that no axis sweeps (read once: the same objects);
    a swept boat field is read and checked in every case: each case equals the scenario read whole from
    its table, takes its value, and a bad value in a later case (past the load's checks) raises the error
    that reading its table whole raises."""
    import dataclasses
    import tomllib

    from sailsim.analysis.sweep import Axis, _replaced, case_reader
    from sailsim.io import scenario_from_dict

    sweep = load_sweep(write_sweep(tmp_path, '[[axis]]\nfield = "boat.sail.area"\nvalues = [0.5, 0.8]\n'
                                             '[[axis]]\nfield = "wind.direction"\nvalues = [0.0, 0.4]\n'))
    read = case_reader(sweep)
    cases = [case_scenario(sweep, i, read) for i in range(len(sweep))]
    for (scenario, (area, direction)) in cases:
        table = _replaced(_replaced(sweep.base, "boat.sail.area", area, "", ""), "wind.direction", direction,
                          "", "")
        assert scenario == scenario_from_dict(table, str(sweep.path), tmp_path)
        assert (scenario.boat.sail.area, scenario.wind.direction) == (area, direction)
    assert all(c[0].control is cases[0][0].control and c[0].solver is cases[0][0].solver for c in cases)
    assert cases[0][0].boat is not cases[2][0].boat and cases[0][0].wind is not cases[1][0].wind
    areas = [0.5, -0.2]  # -0.2 m^2 would be refused by load_sweep; here it reaches the second case
    bad = dataclasses.replace(sweep, axes=(Axis("boat.sail.area", tuple(areas)),))
    read = case_reader(bad)
    assert case_scenario(bad, 0, read)[0].boat.sail.area == 0.5
    with pytest.raises(InputError) as whole:
        scenario_from_dict(_replaced(sweep.base, "boat.sail.area", -0.2, "", ""), str(sweep.path), tmp_path)
    with pytest.raises(InputError) as case:
        case_scenario(bad, 1, read)
    assert str(case.value) == str(whole.value) and "'boat.sail.area' = -0.2" in str(case.value)
    # a boat read again when its environment varies: its 6-DOF defaults depend on the water's density
    from sailsim.io import preset_table, scenario_reader

    boat = {key: value for key, value in preset_table("default").items() if key != "six_dof"}  # inline
    base = {**tomllib.loads(BASE), "boat": boat}
    read = scenario_reader("sweep.toml", tmp_path, {"environment"})
    boats = [read({**base, "environment": {"rho_water": rho}}).boat for rho in (1025.0, 1000.0)]
    assert boats[0].six_dof.displaced_volume != boats[1].six_dof.displaced_volume
    assert boats[1] == scenario_from_dict({**base, "environment": {"rho_water": 1000.0}}).boat
    # the initial state read again when the model varies: the 4-DOF model has a roll
    models = load_sweep(write_sweep(tmp_path, '[[axis]]\nfield = "model"\nvalues = ["3dof", "4dof"]\n'))
    read = case_reader(models)
    initials = [case_scenario(models, i, read)[0].initial for i in range(2)]
    assert "phi" not in initials[0] and initials[1]["phi"] == 0.0 and initials[1]["u"] == 1.0
    assert boats[0].six_dof.displaced_volume == pytest.approx(boats[0].hull.m / 1025.0)

"""``sailsim sweep --scheduler``: chunks as tasks on a real Dask ``LocalCluster`` of worker processes.

The cluster's results.csv is the in-process one byte for byte; a worker killed (SIGKILL) while it runs a
chunk and a client killed and restarted lose and duplicate nothing; a chunk that fails twice is recorded
and the rest goes on; Parquet and NetCDF read back (pandas, xarray) to the CSV's numbers."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.xdist_group("dask")  # one worker: one cluster, one reference run
distributed = pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")

import dask  # noqa: E402  (distributed's own dependency)

from sailsim.analysis.sweep import load_sweep, run_sweep  # noqa: E402
from sailsim.cli import main  # noqa: E402

# 3 s runs: the tests are of where the chunks run and how the file is written, not of the boat
BASE = """
t_final = 3.0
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
times = [0.0, 2.0]
headings = [1.5, 1.0]
"""

# 18 cases: at 3 Hz (a period not a multiple of dt) one by one with simulate(), the others batched
AXES = """
[[axis]]
field = "control.sampling"
values = [10.0, 3.0, "continuous"]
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
CHUNK = 3  # 6 chunks


def write_sweep(folder: Path, axes: str = AXES, base: str = BASE) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(base)
    (folder / "sweep.toml").write_text('base = "base.toml"\n' + axes)
    return folder / "sweep.toml"


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The sweep file and its in-process results.csv (bytes)."""
    folder = tmp_path_factory.mktemp("reference")
    path = write_sweep(folder)
    run_sweep(load_sweep(path), folder / "out", chunk_size=CHUNK)
    return path, (folder / "out" / "results.csv").read_bytes()


@pytest.fixture(scope="module", autouse=True)
def forked_workers():
    """Dask's ``forkserver`` start method for this module's worker processes (Dask's own tests use it):
    each worker is forked from one server process that has imported distributed and sailsim's sweep,
    instead of a new interpreter importing them again (``spawn``, the default: some 2 s a worker here).
    Each is still a process of its own, with nothing of this one's, that a SIGKILL ends."""
    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        # tests/test_polar.py's list too: a process has one forkserver, with the list set last before it
        distributed.utils.get_mp_context().set_forkserver_preload(
            ["distributed", "sailsim.analysis.sweep", "sailsim.analysis.polar"])
        yield


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes of one thread each, as ``--scheduler local:2`` starts them."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=50) as local:
        yield local


@pytest.fixture(scope="module")
def local_run(reference, tmp_path_factory):
    """``sailsim sweep --scheduler local:2`` (a LocalCluster of its own) into a new folder, with Parquet and
    NetCDF too where pyarrow and xarray are installed: (the folder, what it printed)."""
    path, _ = reference
    out = tmp_path_factory.mktemp("local")
    formats = [word for name, module in (("parquet", "pyarrow"), ("netcdf", "xarray"))
               if importlib.util.find_spec(module) for word in ("--format", name)]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(["sweep", str(path), "--out", str(out), "--scheduler", "local:2", "--chunk-size",
                       str(CHUNK), *formats])
    assert status == 0
    return out, printed.getvalue()


def test_two_workers_write_the_in_process_file_byte_for_byte(reference, local_run):
    _, expected = reference
    out, printed = local_run
    assert "2 workers now; dashboard: http://" in printed
    assert "18 cases in 6 chunks; run now: 12 batched" in printed and "6 one by one" in printed
    assert (out / "results.csv").read_bytes() == expected


def test_a_worker_killed_in_a_chunk_loses_and_duplicates_nothing(reference, cluster, tmp_path):
    """After the first chunk, the worker process running another chunk gets SIGKILL: the scheduler runs
    that chunk again elsewhere, and the file is the in-process one (the cluster's nanny then starts a new
    worker in its place for the tests after this one).  The progress counts the cases done on every
    worker, each chunk once, the one run again too."""
    path, expected = reference
    killed, calls = [], []
    with distributed.Client(cluster) as client:
        pids = client.run(os.getpid)

        def kill_a_busy_worker(done, total):
            calls.append((done, total))
            if done == 0 or killed:
                return
            for _ in range(200):
                busy = [worker for worker, keys in client.processing().items()
                        if any("sailsim-chunk" in str(key) for key in keys)]
                if busy:
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.append(pids[busy[0]])
                    return
                time.sleep(0.01)

        report = run_sweep(load_sweep(path), tmp_path, chunk_size=CHUNK, scheduler=cluster.scheduler_address,
                           progress=kill_a_busy_worker)
    assert killed, "no worker was running a chunk to kill"
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0], 0)
    assert report.failed_chunks == () and report.cases == 18
    assert calls[0] == (0, 18) and calls[-1] == (18, 18) and len(calls) == 7
    assert all(b[0] - a[0] == CHUNK for a, b in zip(calls, calls[1:]))
    assert (tmp_path / "results.csv").read_bytes() == expected


def test_a_client_killed_and_restarted_resumes_to_the_same_file(reference, cluster, tmp_path):
    """The client, a process of its own running ``sailsim sweep`` (forked from the server of
    forked_workers rather than a new interpreter: the same command, in some 0.1 s instead of 2 to 4 s), gets
    SIGKILL in the middle of the sweep; the command run again resumes to the in-process file of its chunks
    of one case, whose numbers are those of chunks of three (to an ulp: one boat runs on floats, three on
    NumPy's arrays, whose AVX-512 loops for a power or an exponential may differ from the C library's)."""
    path, of_three = reference
    run_sweep(load_sweep(path), tmp_path / "alone", chunk_size=1)
    expected = (tmp_path / "alone" / "results.csv").read_bytes()
    read = [pd.read_csv(io.BytesIO(data)) for data in (expected, of_three)]
    pd.testing.assert_frame_equal(*read, check_exact=False, rtol=1e-12, atol=1e-12)
    out = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out), "--chunk-size", "1", "--scheduler",
            cluster.scheduler_address]
    client = multiprocessing.get_context("forkserver").Process(target=main, args=(args,))
    client.start()
    try:
        deadline = time.monotonic() + 120
        done = 0
        while done < 2 and client.is_alive() and time.monotonic() < deadline:
            time.sleep(0.02)
            try:
                done = json.loads((out / "sweep.json").read_text())["chunks_done"]
            except (OSError, ValueError):
                pass
        client.kill()
    finally:
        client.join()
    assert client.exitcode == -signal.SIGKILL
    done = json.loads((out / "sweep.json").read_text())["chunks_done"]
    assert 2 <= done < 18, "the client was not killed in the middle of the sweep"
    assert main(args) == 0
    assert (out / "results.csv").read_bytes() == expected


FAILING = """
[[axis]]
field = "t_final"
values = [4.0, 2.0]
[[axis]]
field = "output_dt"
values = [0.5, 3.0]
"""


@pytest.mark.parametrize("where", ["in-process", "cluster"])
def test_a_chunk_that_fails_twice_is_recorded_and_the_rest_goes_on(where, cluster, tmp_path, capsys):
    """Each value alone is valid, but t_final = 2 s with output_dt = 3 s is not: the chunk of that case
    raises on both tries; it gets rows of nan with success = 0, its reason in sweep.json, exit 1."""
    path = write_sweep(tmp_path, FAILING)
    args = ["sweep", str(path), "--out", str(tmp_path / "out"), "--chunk-size", "1"]
    assert main(args + (["--scheduler", cluster.scheduler_address] if where == "cluster" else [])) == 1
    out = capsys.readouterr().out
    assert "chunk 3 (cases 3 to 3) failed twice: InputError:" in out and "'output_dt' = 3.0" in out
    table = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(table["case"]) == [0, 1, 2, 3] and list(table["success"]) == [1, 1, 1, 0]
    assert table.loc[3, ["final_speed", "mean_speed"]].isna().all()
    assert table.loc[:2, "final_speed"].notna().all()
    failures = json.loads((tmp_path / "out" / "sweep.json").read_text())["failed_chunks"]
    assert [(f["chunk"], f["cases"]) for f in failures] == [(3, [3, 3])]
    assert main(args) == 1  # resumed: nothing runs, the failure is reported again
    assert "chunk 3 (cases 3 to 3) failed twice" in capsys.readouterr().out


def test_parquet_and_netcdf_read_back_to_the_numbers_of_the_csv(reference, local_run):
    pytest.importorskip("pyarrow")
    xr = pytest.importorskip("xarray")
    import pyarrow.parquet as pq
    _, expected = reference
    tmp_path, _ = local_run
    assert (tmp_path / "results.csv").read_bytes() == expected
    csv = pd.read_csv(tmp_path / "results.csv", engine="python")
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "results.parquet"), csv)
    schema = pq.read_schema(tmp_path / "results.parquet")
    units = {field.name: field.metadata[b"unit"].decode() for field in schema}
    assert units == {"case": "1", "control.sampling": "Hz", "wind.direction": "rad", "control.k1": "1/s",
                     "final_speed": "m/s", "mean_speed": "m/s", "final_heading_error": "rad", "success": "1"}

    with xr.open_dataset(tmp_path / "results.nc") as dataset:
        assert dataset["final_speed"].dims == ("control.sampling", "wind.direction", "control.k1")
        assert list(dataset["control.sampling"].values) == ["10.0", "3.0", "continuous"]
        np.testing.assert_array_equal(dataset["wind.direction"].values, [-0.3, 0.0, 0.3])
        for name in ("case", "final_speed", "mean_speed", "final_heading_error", "success"):
            np.testing.assert_array_equal(dataset[name].values.ravel(), csv[name].to_numpy())
        # the grid: each row's swept values are the coordinates of its cell
        cell = dataset.sel({"control.sampling": "3.0", "wind.direction": 0.3}).isel({"control.k1": 1})
        row = csv[(csv["control.sampling"] == "3.0") & (csv["wind.direction"] == 0.3)].iloc[1]
        assert float(cell["control.k1"]) == row["control.k1"]
        assert float(cell["final_speed"]) == row["final_speed"]
        assert {name: dataset[name].attrs["units"] for name in dataset.variables} == units


def test_netcdf_needs_axes_that_can_be_dimensions(tmp_path, capsys):
    """An axis of arrays is no coordinate: refused before anything runs, one line naming the axis."""
    axes = '[[axis]]\nfield = "control.reference.headings"\nvalues = [[1.5, 1.0], [1.0, 0.5]]\n'
    path = write_sweep(tmp_path, axes)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--format", "netcdf"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sweep.toml: field 'axis[0].values' = [[1.5, 1.0], [1.0, 0.5]]" in err
    assert "--format parquet" in err and not (tmp_path / "out").exists()


def test_a_bad_scheduler_is_one_line(tmp_path, capsys):
    path = write_sweep(tmp_path, '[[axis]]\nfield = "control.k1"\nvalues = [3.0]\n')
    for address, words in (("local:0", "'local:0': expected local:N"), ("local:two", "'local:two'")):
        assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--scheduler", address]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("sailsim: error: command line: field '--scheduler'")
        assert words in err

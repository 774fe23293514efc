"""A sweep's directory: damaged manifests and results refused with one line (nothing on disk changed), and
the lock that keeps a second process off it, portable (no ``fcntl`` imported until a lock is taken)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sailsim.analysis.sweep import load_sweep, run_sweep
from sailsim.cli import main

BASE = """
t_final = 2.0
[boat]
preset = "default"
[wind]
speed = 5.0
[initial]
psi = 1.0
u = 1.0
[control]
mode = "heading"
[control.reference]
times = [0.0]
headings = [1.5]
"""
AXES = '[[axis]]\nfield = "wind.direction"\nvalues = [-0.2, 0.0, 0.2, 0.4, 0.6]\n'


@pytest.fixture(scope="module")
def finished_once(tmp_path_factory):
    """A sweep of 5 cases in chunks of 2, run to the end into ``out`` of its folder, once per module."""
    folder = tmp_path_factory.mktemp("finished")
    (folder / "base.toml").write_text(BASE)
    (folder / "sweep.toml").write_text('base = "base.toml"\n' + AXES)
    run_sweep(load_sweep(folder / "sweep.toml"), folder / "out", chunk_size=2)
    return folder


@pytest.fixture
def finished(finished_once, tmp_path):
    """That finished sweep copied file for file into ``tmp_path`` (``tmp_path/out``); its sweep file."""
    shutil.copytree(finished_once, tmp_path, dirs_exist_ok=True)
    return tmp_path / "sweep.toml"


def manifest_without(key):
    def damage(out: Path):
        manifest = json.loads((out / "sweep.json").read_text())
        del manifest[key]
        (out / "sweep.json").write_text(json.dumps(manifest))
    return damage


def manifest_with(**changes):
    def damage(out: Path):
        manifest = json.loads((out / "sweep.json").read_text())
        (out / "sweep.json").write_text(json.dumps({**manifest, **changes}))
    return damage


def cut(name, keep):
    def damage(out: Path):
        data = (out / name).read_bytes()
        (out / name).write_bytes(data[:keep(len(data))])
    return damage


@pytest.mark.parametrize("damage, words", [
    (cut("sweep.json", lambda n: 0), "sweep.json: damaged: not the JSON object a sweep writes (Expecting"),
    (cut("sweep.json", lambda n: n // 2), "sweep.json: damaged: not the JSON object a sweep writes"),
    (lambda out: (out / "sweep.json").write_text("[1, 2]"), "not the JSON object a sweep writes (a list)"),
    (manifest_without("results_bytes"), "sweep.json: damaged: field 'results_bytes' = missing, expected"),
    (manifest_without("chunk_size"), "field 'chunk_size' = missing"),
    (manifest_with(chunks_done="3"), "field 'chunks_done' = '3', expected a JSON int"),
    (manifest_with(chunks_done=4), "field 'chunks_done' = 4, expected an integer from 0 to 3, the number of"),
    (manifest_with(chunks_done=-1), "field 'chunks_done' = -1, expected an integer from 0 to 3"),
    (manifest_with(failed_chunks=[{"chunk": 1}]), "field 'failed_chunks' = [{'chunk': 1}]"),
    (cut("results.csv", lambda n: n - 10), "results.csv: damaged: cut short"),
    (cut("results.csv", lambda n: 0), "results.csv: damaged: cut short: 0 bytes"),
    # a manifest that counts fewer chunks than its bytes hold (or more): a resume would lose or repeat rows
    (manifest_with(chunks_done=2), "are not the header and the 4 rows of the 2 chunks done"),
    (manifest_with(results_bytes=40), "are not the header and the 5 rows of the 3 chunks done"),
    (lambda out: (out / "results.csv").unlink(), "results.csv: damaged: missing, with 3 chunks done"),
])
def test_a_damaged_sweep_directory_is_one_line_and_nothing_on_disk_changes(finished, damage, words, capsys):
    out = finished.parent / "out"
    damage(out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["sweep", str(finished), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"sailsim: error: {out}") and words in err
    assert f"remove {out} (or choose another --out) to start again" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_resumed_sweep_writes_one_row_per_case(finished, capsys):
    """The rows of an unfinished chunk past the recorded bytes are dropped and run again: 5 rows, cases
    0-4 once each, whatever was cut off."""
    out = finished.parent / "out"
    whole = (out / "results.csv").read_bytes()
    manifest = json.loads((out / "sweep.json").read_text())
    lines = whole.splitlines(keepends=True)
    (out / "results.csv").write_bytes(b"".join(lines[:4]) + lines[4][:7])  # header, 3 rows and a bit
    (out / "sweep.json").write_text(json.dumps({**manifest, "chunks_done": 1,
                                                "results_bytes": len(b"".join(lines[:3]))}))
    assert main(["sweep", str(finished), "--out", str(out)]) == 0
    assert "5 cases in 3 chunks (1 done before)" in capsys.readouterr().out
    assert (out / "results.csv").read_bytes() == whole


HOLD = """
import sys
from pathlib import Path
sys.modules["fcntl"] = None  # as on Windows, where there is no fcntl
import sailsim.cli, sailsim.analysis.sweep, sailsim.analysis.sweep_dask
import sailsim.analysis.sweep_formats
try:
    sailsim.cli.main(["sweep", "--help"])
except SystemExit as done:
    if done.code != 0:
        raise
del sys.modules["fcntl"]  # fcntl back, for the lock
from sailsim.analysis.sweep import _locked
with _locked(Path(sys.argv[1])):
    print("held", flush=True)
    sys.stdin.read()
"""


@pytest.fixture(scope="module")
def holder(finished_once, tmp_path_factory):
    """One process for two tests: without fcntl it imports every sweep module and parses ``sweep --help``;
    then, fcntl back, it holds the lock of a copy of the finished sweep's directory until it is killed.
    (The process, what it printed before it held the lock, the copy's sweep file.)"""
    folder = tmp_path_factory.mktemp("held")
    shutil.copytree(finished_once, folder, dirs_exist_ok=True)
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(folder / "out")], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    printed = []
    for line in process.stdout:
        if line == "held\n":
            break
        printed.append(line)
    yield process, "".join(printed), folder / "sweep.toml"
    process.kill()
    process.communicate()


def test_a_second_process_on_the_same_directory_is_refused_until_the_first_ends(holder, capsys):
    """Another process holds the directory's lock: the sweep is refused with one line and changes nothing;
    once that process is killed (no clean exit), the lock is free and the sweep goes on."""
    process, _, sweep = holder
    out = sweep.parent / "out"
    assert process.poll() is None, "the other process did not take the lock"
    before = (out / "results.csv").read_bytes()
    assert main(["sweep", str(sweep), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"sailsim: error: {out}: another sweep is running into this directory\n"
    assert (out / "results.csv").read_bytes() == before
    process.kill()
    process.wait()
    assert main(["sweep", str(sweep), "--out", str(out)]) == 0
    assert "(3 done before)" in capsys.readouterr().out


def test_the_command_line_starts_without_fcntl(holder):
    """As on Windows, where there is no fcntl: every sweep module imports, and the CLI parses (in the
    process of the lock test, before it imports fcntl for the lock)."""
    process, printed, _ = holder
    assert "--scheduler ADDRESS" in printed, process.stderr.read() if process.poll() is not None else ""


@pytest.mark.parametrize("module, args, words", [
    ("distributed", ["--scheduler", "local:2"],
     "field '--scheduler' = 'local:2': expected an installed Dask (sweeps on a Dask cluster need "
     "dask.distributed: pip install 'sailsim[dask]')"),
    ("pyarrow", ["--format", "parquet"], "--format parquet needs pyarrow: pip install 'sailsim[parquet]'"),
    ("xarray", ["--format", "netcdf"], "--format netcdf needs xarray: pip install 'sailsim[netcdf]'"),
])
def test_a_missing_extra_is_one_line_naming_it(finished, monkeypatch, capsys, module, args, words):
    """Without the optional package (hidden from import), the command says which extra to install and
    runs nothing."""
    monkeypatch.setitem(sys.modules, module, None)
    out = finished.parent / "new"
    assert main(["sweep", str(finished), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and not out.exists()

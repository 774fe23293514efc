"""Shared fixtures: the default boat, a boat with isotropic added mass, and small helpers."""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import os
import signal

import numpy as np
import pytest

from sailsim.params import Environment
from sailsim.presets import DEFAULT_BOAT

# "auto" means the NumPy engine here: the JAX engine compiles once per shape of scenario, and the suite
# runs many shapes; tests/test_fast_path.py runs the JAX engine and checks it against this one
os.environ.setdefault("SAILSIM_ENGINE", "numpy")
# XLA compiles the suite's many small JAX programs without LLVM's optimisation passes and with its older
# loop emitter for fused operations (the one-boat program's own option, sailsim.sim.jax_single): on a cold
# compilation cache (a fresh CI machine) XLA takes a third less time over the JAX-heavy tests; they pass alike
# and run no slower (their programs are small); the persistent cache keeps these programs apart from the
# optimised ones.  (The whole suite, cold, alternately: 77.9 and 75.4 s wall, 135 and 128 s of CPU, with
# the older emitter; 82.0 and 85.2 s wall, 144 and 147 s of CPU, with the newer one at this level.)
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false")
# Python's garbage collector less often in the test processes (a collection after 20,000 allocations,
# not 700), and not through the modules' objects once collected: JAX's tracing makes many short-lived
# objects, and each worker spent 4.1-4.3 s of its ~90 s in 3,200 collections; now 1.2-1.4 s in about 100.
gc.set_threshold(20_000, 20, 20)


def pytest_collection_finish(session):
    gc.freeze()  # the objects of the imports and of the collection: kept for the whole run anyway


@pytest.fixture
def boat():
    return DEFAULT_BOAT


@pytest.fixture
def env():
    return Environment()


def with_hull(boat, **changes):
    """``boat`` with some hull fields replaced."""
    return dataclasses.replace(boat, hull=dataclasses.replace(boat.hull, **changes))


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def assert_one_line_input_error(path, parts, tmp_path, capsys):
    """Loading the scenario file ``path`` raises a one-line InputError that starts with the file and
    contains every string of ``parts``; ``sailsim simulate`` on it exits 2 printing that line."""
    from sailsim.cli import main
    from sailsim.io import InputError, load_scenario

    with pytest.raises(InputError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path))
    for part in parts:
        assert part in message
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err


@contextlib.contextmanager
def children_sigint(handler):
    """Processes started within get SIGINT ignored (``handler`` SIG_IGN, as in a shell's background job) or
    not (``signal.default_int_handler``, as at a terminal's prompt), whatever this process's own: a child
    inherits an ignored signal, and a handled one as the default."""
    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)

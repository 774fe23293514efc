"""Compiled runs kept between processes (:mod:`sailsim.sim.programs`): a stored program is loaded, not traced
again, and gives the traced run's numbers bit for bit; its key is the same in another process and changes
with what the program depends on, the user's own code included; a program of what the key cannot vouch
for is not stored."""

from __future__ import annotations

import contextlib
import dataclasses
import fractions
import hashlib
import os
import shutil
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

from sailsim.control import Command
from sailsim.io import load_scenario
from sailsim.physics.frames import wrap_angle
from sailsim.sim import simulate

jax = pytest.importorskip("jax")
from sailsim.physics import coefficients  # noqa: E402
from sailsim.sim import jax_backend, jax_single, programs  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TRACED = "/jax/core/compile/jaxpr_trace_duration"


@contextlib.contextmanager
def traces():
    """The names of the functions that JAX traces within the block."""
    names = []

    def listen(event, duration, fun_name=None, **_):
        if event == TRACED:
            names.append(fun_name)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield names
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)


class HoldHeading:
    """A user's PD heading hold at 10 Hz, written against the observation's array namespace."""

    period = 0.1

    def __init__(self, psi_ref, kp=1.5):
        self.psi_ref, self.kp = psi_ref, kp

    def init(self, observation):
        return None

    def step(self, state, t, observation):
        error = wrap_angle(observation.psi - self.psi_ref)
        return state, Command(-0.8, self.kp * error + 0.5 * observation.r)


@pytest.mark.parametrize("controller", [None, HoldHeading(0.3)], ids=["the scenario's", "the user's"])
def test_a_stored_run_is_loaded_not_traced_and_gives_the_traced_numbers(controller, tmp_path, monkeypatch):
    """Fig. 4 (5 s) on the compiled one-boat engine, with the scenario's controller or a class of the user's,
    with no program in memory (as in a new process): the first run traces the integrator (``flat``: ``run``
    in the export) and stores it; the next loads it and traces only the call into it; both give the numbers
    of the plain jitted run (the store off) bit for bit."""
    monkeypatch.setenv("SAILSIM_PROGRAMS", str(tmp_path))
    scenario = dataclasses.replace(load_scenario(EXAMPLES / "step_response.toml"), t_final=5.0)
    scenario = dataclasses.replace(scenario, solver=dataclasses.replace(scenario.solver, engine="jax"))

    def fresh_run():
        jax_single._compiled.cache_clear()
        with traces() as names:
            return simulate(scenario, controller=controller), names

    stored, traced = fresh_run()
    assert "flat" in traced and len(os.listdir(tmp_path)) == 1
    loaded, traced_again = fresh_run()
    assert traced_again == ["call"] and len(os.listdir(tmp_path)) == 1
    monkeypatch.setenv("SAILSIM_PROGRAMS", "off")
    plain, traced_plain = fresh_run()
    assert "run" in traced_plain and plain.names == loaded.names
    for name in plain.names:
        assert np.array_equal(loaded[name], plain[name]) and np.array_equal(stored[name], plain[name]), name


def toy(x, scale):
    return {"sine": jax.numpy.sin(x) * scale, "pair": (x.sum(), scale)}


def reads_a_module(x, scale):
    return toy(x, helpers.scale)


helpers = types.ModuleType("helpers")  # a module of the user's: its code is not in the key


def test_a_program_is_stored_unless_its_parts_hold_what_the_key_cannot_vouch_for(tmp_path, monkeypatch):
    """A toy program: stored with parts of NumPy's (the same outputs as the plain jit, one file per kind of
    arguments: float64, float32) or with a function of this test's module; not stored with a function
    that reads a module of the user's; traced inside ``jax.vmap``, run as the plain jit, not stored."""
    monkeypatch.setenv("SAILSIM_PROGRAMS", str(tmp_path))
    jitted = jax.jit(toy)
    x = np.linspace(0.0, 1.0, 5)
    program = programs.Program(jitted, ("toy", np.cos))
    for array in (x, x.astype(np.float32)):
        out, expected = program(array, 2.0), jitted(array, 2.0)
        assert jax.tree_util.tree_structure(out) == jax.tree_util.tree_structure(expected)
        for a, b in zip(jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(expected)):
            assert a.dtype == b.dtype and np.array_equal(a, b)
    assert len(os.listdir(tmp_path)) == 2
    assert np.array_equal(programs.Program(jitted, ("toy", toy))(x, 2.0)["sine"], expected_sine(x))
    assert len(os.listdir(tmp_path)) == 3
    assert np.array_equal(programs.Program(jitted, ("toy", reads_a_module))(x, 2.0)["sine"], expected_sine(x))
    batched = jax.vmap(programs.Program(jitted, ("toy", np.sin)), in_axes=(0, None))(np.stack([x, x]), 2.0)
    assert np.array_equal(batched["sine"][1], expected_sine(x)) and len(os.listdir(tmp_path)) == 3


MINE = """
import dataclasses
from typing import NamedTuple

import numpy as np
from sailsim.control import Command
from sailsim.control.interface import Controller

GAIN = 1.5


@dataclasses.dataclass(frozen=True)
class Gains:
    kd: float = 0.5
    limits: tuple = dataclasses.field(default_factory=lambda: (-0.6, 0.6))


class Memory(NamedTuple):
    error: float = 0.0


def rudder(error, rate, gains):
    return np.clip(GAIN * error + gains.kd * rate, *gains.limits)


class Base:
    delta_s = -0.8

    def sail(self):
        return self.delta_s


class Hold(Base, Controller):
    period = 0.1

    def __init__(self, psi_ref, gains=Gains()):
        self.psi_ref, self.gains = psi_ref, gains

    def init(self, observation):
        return Memory()

    def step(self, state, t, observation):
        error = observation.psi - self.psi_ref
        return Memory(error), Command(self.sail(), rudder(error, observation.r, self.gains))
"""

OTHER_PROCESS = """
import hashlib, sys
sys.path.insert(0, sys.argv[1])
import my_controller
from sailsim.sim import programs
print(hashlib.sha256(repr(programs.describe(my_controller.Hold(0.3))).encode()).hexdigest())
"""


def test_the_users_code_is_known_by_its_contents(tmp_path, monkeypatch):
    """A controller of the user's module (an object of a class of sailsim's protocol and a base of the
    module, whose method calls a function of the module, which reads a global; a dataclass field, a named
    tuple state): the same description in another process (with another string hash seed), another with
    the global, the base class's attribute, a method or a field of the object or of its dataclass changed;
    Foreign where it reads a module of the user's, an object of the standard library's (whose value is not
    seen) or NumPy's random generator."""
    (tmp_path / "my_controller.py").write_text(MINE)
    monkeypatch.syspath_prepend(str(tmp_path))
    import my_controller

    def digest(obj):
        return hashlib.sha256(repr(programs.describe(obj)).encode()).hexdigest()

    before = digest(my_controller.Hold(0.3))
    child = subprocess.run([sys.executable, "-c", OTHER_PROCESS, str(tmp_path)], capture_output=True,
                           text=True, timeout=60, env={**os.environ, "PYTHONHASHSEED": "4321"}, check=True)
    assert child.stdout.strip() == before
    assert digest(my_controller.Hold(0.4)) != before
    assert digest(my_controller.Hold(0.3, my_controller.Gains(kd=0.6))) != before
    for target, name, value in ((my_controller, "GAIN", 1.6), (my_controller.Base, "delta_s", -0.7),
                                (my_controller.Base, "sail", lambda self: -0.8)):
        monkeypatch.setattr(target, name, value)
        assert digest(my_controller.Hold(0.3)) != before, name
        monkeypatch.undo()
        assert digest(my_controller.Hold(0.3)) == before, name
    for value in (types.ModuleType("helpers"), fractions.Fraction(3, 2), np.random.default_rng(1)):
        monkeypatch.setattr(my_controller, "GAIN", value)
        with pytest.raises(programs.Foreign):
            programs.describe(my_controller.Hold(0.3))


def expected_sine(x):
    return np.asarray(jax.jit(toy)(x, 2.0)["sine"])


def test_a_damaged_store_is_made_again(tmp_path, monkeypatch):
    """A stored file cut short, overwritten, or with one bit flipped (which the program's deserialisation
    would take): the program is traced again, gives the same outputs and is stored whole again."""
    monkeypatch.setenv("SAILSIM_PROGRAMS", str(tmp_path))
    x = np.linspace(0.0, 1.0, 5)
    first = programs.Program(jax.jit(toy), ("toy",))(x, 3.0)
    (path,) = tmp_path.iterdir()
    whole = path.read_bytes()
    middle = len(whole) // 2
    flipped = whole[:middle] + bytes([whole[middle] ^ 4]) + whole[middle + 1:]  # loads, but not its checksum
    for damaged in (whole[:middle], b"x" * len(whole), flipped):
        path.write_bytes(damaged)
        assert programs._load(jax, str(path)) is None
        again = programs.Program(jax.jit(toy), ("toy",))(x, 3.0)
        assert np.array_equal(again["sine"], first["sine"]) and programs._load(jax, str(path)) is not None


STATE = """
from sailsim.sim import programs
print(programs._sailsim_state())
for line in programs.attribute_digests():
    print(*line)
"""


def test_the_key_is_another_process_s_and_changes_with_sailsim(tmp_path, monkeypatch):
    """sailsim's state (its files and modules): the same digest in a new process that has loaded nothing
    else (and hashes strings with another seed) and after runs have filled sailsim's caches; another digest
    with a constant patched (the same once restored) or a foil model of sailsim's registered; none (Foreign)
    with a module of the user's registered.  The files' digest changes with one byte of one file."""
    before = programs._sailsim_state()
    child = subprocess.run([sys.executable, "-c", STATE], capture_output=True, text=True, timeout=60,
                           env={**os.environ, "PYTHONHASHSEED": "12345"}, check=True)
    digest, *lines = child.stdout.split("\n")[:-1]
    theirs, ours = {tuple(line.split()) for line in lines}, set(programs.attribute_digests())
    assert sorted({line[:2] for line in ours ^ theirs}) == []  # the globals described differently
    assert digest == before
    simulate(dataclasses.replace(load_scenario(EXAMPLES / "step_response.toml"), t_final=2.0))
    assert programs._sailsim_state() == before
    monkeypatch.setattr(jax_backend, "VECTORISE_FROM", 5)
    patched = programs._sailsim_state()
    monkeypatch.undo()
    assert patched != before and programs._sailsim_state() == before
    monkeypatch.setitem(coefficients.MODELS, "paper-again", coefficients.paper)
    assert programs._sailsim_state() != before
    monkeypatch.setitem(coefficients.MODELS, "mine", types.ModuleType("my_foils"))
    with pytest.raises(programs.Foreign):
        programs._sailsim_state()
    monkeypatch.undo()
    copy = tmp_path / "sailsim"
    shutil.copytree(programs.PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert programs._sources(str(copy)) == programs._sources()
    kernel = copy / "physics" / "hull.py"
    kernel.write_text(kernel.read_text() + "\n")
    assert programs._sources.__wrapped__(str(copy)) != programs._sources()


def test_the_store_keeps_its_most_recently_used_programs(tmp_path, monkeypatch):
    """With room for two programs, a third stored drops the one used least recently (one loaded since is
    kept)."""
    monkeypatch.setenv("SAILSIM_PROGRAMS", str(tmp_path))
    monkeypatch.setattr(programs, "MOST_PROGRAMS", 2)
    x = np.linspace(0.0, 1.0, 3)
    for scale in (1.0, 2.0):
        programs.Program(jax.jit(toy), ("toy", scale))(x, scale)
        time.sleep(0.01)  # distinct times of use
    first, second = sorted(tmp_path.iterdir(), key=lambda path: path.stat().st_mtime)
    programs.Program(jax.jit(toy), ("toy", 1.0))(x, 1.0)  # the first, loaded: used now
    programs.Program(jax.jit(toy), ("toy", 3.0))(x, 3.0)
    assert first.exists() and not second.exists() and len(list(tmp_path.iterdir())) == 2


def test_compiler_options_reach_xla_traced_or_loaded_and_are_left_out_inside_another_trace(tmp_path,
                                                                                          monkeypatch):
    """A program's compiler options are XLA's for its compilation, the store off or on (the program then
    loaded): an option XLA does not know fails the call, the one-boat program's own give the plain jit's
    numbers; inside another trace (``jax.vmap``) they are left out, as JAX takes options for a whole
    program only, and the program runs."""
    x = np.linspace(0.0, 1.0, 4)
    unknown = {"xla_no_such_option": True}
    for store in ("off", str(tmp_path)):
        monkeypatch.setenv("SAILSIM_PROGRAMS", store)
        with pytest.raises(jax.errors.JaxRuntimeError, match="xla_no_such_option"):
            programs.Program(jax.jit(toy), ("toy", "unknown", store), unknown)(x, 1.5)
        ours = programs.Program(jax.jit(toy), ("toy", "ours", store), jax_single.COMPILER_OPTIONS)
        assert np.array_equal(ours(x, 1.5)["sine"], jax.jit(toy)(x, 1.5)["sine"])
    assert any(tmp_path.iterdir())  # the second round's programs were stored
    inside = jax.vmap(programs.Program(jax.jit(toy), ("toy", "unknown"), unknown), in_axes=(0, None))
    assert np.array_equal(inside(np.stack([x, x]), 1.5)["sine"][1], jax.jit(toy)(x, 1.5)["sine"])


def test_a_store_that_cannot_be_written_leaves_nothing_and_runs(tmp_path, monkeypatch):
    """The store's file not put in place (a full disk, say): the program runs all the same, with the plain
    jit's outputs, and no part-written file is left in the store."""
    monkeypatch.setenv("SAILSIM_PROGRAMS", str(tmp_path))

    def full(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(programs.os, "replace", full)
    x = np.linspace(0.0, 1.0, 4)
    out = programs.Program(jax.jit(toy), ("toy", "full"))(x, 1.5)
    assert np.array_equal(out["sine"], jax.jit(toy)(x, 1.5)["sine"]) and list(tmp_path.iterdir()) == []

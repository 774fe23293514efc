"""Compiled runs kept between processes: :class:`Program`, a jitted run exported once and loaded later.

JAX's persistent compilation cache (:func:`sailsim.sim.jax_backend.enable_cache`) keeps XLA's compilation
of a program between processes, but every process still traces the Python code (models, controller,
integrator) into that program and lowers it: about 0.4 s for one boat's integrator, 1 to 3 s for a batch
of stall-aware boats, paid before the first step.  A :class:`Program` keeps each program as JAX exports
it (``jax.export``: its StableHLO and calling convention) under a key of its own; a later process with the
same key loads it (a few ms), lowers a call of it (tens of ms) and finds its compilation in JAX's cache.

The key holds everything the traced program can depend on:

- the program's parts: the engine's static settings and the skeleton of its data (types, static fields),
  and the kinds of its arguments (pytree structure, shapes, dtypes, ``jax_enable_x64``);
- sailsim as it runs: every file of the package, and the state of its loaded modules (their globals and
  their classes' attributes: numbers, tables, registries such as the foil models', functions), so that an
  edited file or a patched function or constant gives another key;
- the versions of Python, NumPy, SciPy, JAX and jaxlib, JAX's configuration, ``XLA_FLAGS`` and the
  default backend.

Code of the user's own (a controller class, a wind given as a function, a kernel patched in) is in the key by
its contents: a function by its bytecode, constants, defaults, closure and the globals it names, a class
by its bases and attributes, an object by its class and fields, each described in turn.  JAX's functions
are pure (what they read at trace time is what the program is made of), so an edit of any of these gives
another key.  What the key cannot vouch for makes a program that is not stored, traced in each process as
before: a module of the user's (a foil model registered from one, or named by their code), a class or
object of compiled code from outside NumPy, SciPy and JAX, an object of the standard library's that their
code reads (its value is not seen).  A run whose arrays are split across several devices is stored with
their placement (the mesh, the split, the devices) in its key.  Nothing is stored without the
``flatbuffers`` package (which ``pip install 'sailsim[jax]'`` brings).

The store is ``programs/`` in ``$SAILSIM_CACHE`` (or ``~/.cache/sailsim/jax``), or ``$SAILSIM_PROGRAMS``,
one file per program (the :data:`MOST_PROGRAMS` most recently used); it may be deleted at any time.
``SAILSIM_PROGRAMS=off`` turns it off.  Its files are loaded with ``pickle``: as with JAX's own cache, the
directory must be the user's own.
"""

from __future__ import annotations

import collections
import contextlib
import enum
import functools
import hashlib
import importlib
import importlib.metadata
import importlib.util
import os
import pickle
import re
import sys
import tempfile
import types

import numpy as np

__all__ = ["Program", "cache_directory", "store_directory", "describe", "Foreign", "module_states",
           "attribute_digests", "MOST_PROGRAMS", "UNTRACED", "VERSIONED"]

#: Packages outside the standard library whose code a stored program may use: their versions are in the key.
VERSIONED = ("numpy", "scipy", "jax", "jaxlib")

#: JAX settings that do not change a traced program (caches, logs, dumps).
_UNTRACED = re.compile(r"cache|log|dump|explain|pprint|traceback|source_url")

_FORMAT = b"sailsim-program-1\n"

#: The most programs kept in the store (about 0.1 to 0.5 MB each): the least recently used go first.
MOST_PROGRAMS = 1000

#: The sailsim package's directory.
PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Foreign(Exception):
    """A value whose code or contents the key cannot vouch for (a module of the user's, compiled code from
    outside sailsim, NumPy, SciPy, JAX and the standard library, a sailsim class not found under its name,
    an object of the standard library's read by the user's code)."""


def cache_directory() -> str:
    """sailsim's JAX cache: ``$SAILSIM_CACHE``, else ``~/.cache/sailsim/jax``."""
    default = os.path.join(os.path.expanduser("~"), ".cache", "sailsim", "jax")
    return os.environ.get("SAILSIM_CACHE") or default


def store_directory() -> str | None:
    """Where programs are stored (``$SAILSIM_PROGRAMS``, else ``programs`` in :func:`cache_directory`), or
    None when storing is off (``SAILSIM_PROGRAMS=off``, or no flatbuffers)."""
    chosen = os.environ.get("SAILSIM_PROGRAMS", "")
    if chosen.lower() == "off" or importlib.util.find_spec("flatbuffers") is None:  # jax.export needs it
        return None
    return chosen or os.path.join(cache_directory(), "programs")


class Program:
    """``jitted`` (a ``jax.jit`` function of arrays and pytrees of arrays) called through the store: the
    same outputs, bit for bit.  ``parts``: what the traced program is made of besides its arguments'
    kinds (a tuple for :func:`describe`); ``compiler_options``: XLA's for its compilation, loaded or not
    (the persistent cache's key includes them; the stored export does not), unless it is called inside
    another trace (JAX takes options for a whole program only)."""

    def __init__(self, jitted, parts, compiler_options=None):
        import jax

        self.jitted, self.parts, self.compiler_options = jitted, parts, compiler_options
        # the plain call: ``jitted`` with the compiler options (a top-level jit of it)
        self.whole = (jitted if compiler_options is None
                      else jax.jit(jitted, compiler_options=compiler_options))
        self.runners: dict = {}  # an argument signature -> (the jitted call of the export, output tree)

    def __call__(self, *args, **keywords):
        import jax

        leaves, tree = jax.tree_util.tree_flatten((args, keywords))
        if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):  # inside jax.vmap, say
            return self.jitted(*args, **keywords)
        signature = (bool(jax.config.jax_enable_x64), tree, tuple(map(_kind, leaves)))
        runner = self.runners.get(signature)
        if runner is None:
            runner = self.runners[signature] = self._runner(jax, signature, leaves, tree)
        if runner is False:
            return self.whole(*args, **keywords)
        call, out_tree = runner
        return jax.tree_util.tree_unflatten(out_tree, call(*leaves))

    def __getattr__(self, name):  # the jitted function's other attributes: lower, trace, eval_shape
        if name in ("jitted", "parts", "compiler_options", "whole", "runners"):
            raise AttributeError(name)
        return getattr(self.jitted, name)

    def _runner(self, jax, signature, leaves, tree):
        """The export of this program for ``signature``, loaded or made (and stored), and jitted; False
        where it is not to be stored."""
        directory = store_directory()
        if directory is None:
            return False
        try:
            key = hashlib.sha256(repr((describe(self.parts), _sailsim_state(), _context(jax),
                                       signature)).encode()).hexdigest()
        except Exception:  # noqa: BLE001 - Foreign, or a value describe does not know: not stored
            return False
        path = os.path.join(directory, key[:40] + ".jaxprog")
        loaded = _load(jax, path)
        if loaded is None:
            out_trees = []

            def flat(*leaves):
                args, keywords = tree.unflatten(leaves)
                outputs, out_tree = jax.tree_util.tree_flatten(self.jitted(*args, **keywords))
                out_trees.append(out_tree)
                return outputs

            try:
                exported = jax.export.export(jax.jit(flat))(*leaves)
            except Exception:  # noqa: BLE001 - not exportable: the plain jit says why, if it fails at all
                return False
            serialized = exported.serialize()
            _save(path, serialized, out_trees[0])
            # run as loaded in a later process: a deserialised export's outputs are not weakly typed, and
            # a program called with them (a functional env's next step) has the same key in every process
            loaded = jax.export.deserialize(serialized), out_trees[0]
        exported, out_tree = loaded
        return jax.jit(exported.call, compiler_options=self.compiler_options), out_tree


def _kind(leaf):
    """What a compiled call needs to know of an argument: a Python scalar's type (weakly typed), an array's
    type, shape, dtype and weak type, and where it is split across devices, how and on which."""
    if isinstance(leaf, (bool, int, float, complex)):
        return type(leaf).__name__
    dtype = getattr(leaf, "dtype", None)  # a NumPy or JAX array (a JAX key array's dtype is no NumPy one)
    sharding = getattr(leaf, "sharding", None)
    placed = None if sharding is None or len(sharding.device_set) == 1 else (
        repr(sharding), tuple(sorted((device.platform, device.id) for device in sharding.device_set)))
    return (type(leaf).__name__, tuple(np.shape(leaf)), str(dtype), bool(getattr(leaf, "weak_type", False)),
            placed)


def _load(jax, path):
    """``(exported, out_tree)`` from ``path``, or None where it is missing, damaged or of another format."""
    try:
        with open(path, "rb") as file:
            content = file.read()
        head, digest, payload = content[:len(_FORMAT)], content[len(_FORMAT):len(_FORMAT) + 32], \
            content[len(_FORMAT) + 32:]
        if head != _FORMAT or hashlib.sha256(payload).digest() != digest:
            return None
        serialized, out_tree = pickle.loads(payload)
        loaded = jax.export.deserialize(bytearray(serialized)), out_tree
    except Exception:  # noqa: BLE001 - any damage: the program is made again
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # used now: the last to go (_prune)
    return loaded


def _save(path, serialized, out_tree) -> None:
    """Store atomically (a whole file or none); a store that cannot be written is skipped."""
    try:
        payload = pickle.dumps((bytes(serialized), out_tree))
        os.makedirs(os.path.dirname(path), exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".part")
        try:
            with os.fdopen(handle, "wb") as file:
                file.write(_FORMAT + hashlib.sha256(payload).digest() + payload)
            os.replace(temporary, path)
        finally:
            with contextlib.suppress(OSError):
                os.remove(temporary)  # a write cut short (a full disk): no part left behind
        _prune(os.path.dirname(path))
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        pass


def _prune(directory: str) -> None:
    """The store cut to its :data:`MOST_PROGRAMS` most recently used programs."""
    programs = [entry for entry in os.scandir(directory) if entry.name.endswith(".jaxprog")]
    if len(programs) > MOST_PROGRAMS:
        programs.sort(key=lambda entry: entry.stat().st_mtime)
        for entry in programs[:len(programs) - MOST_PROGRAMS]:
            with contextlib.suppress(OSError):
                os.remove(entry.path)


# ------------------------------------------------------------------------------------------ the key


def _allowed(module: str | None) -> bool:
    """Whether code of ``module`` is in the key: sailsim's (its files), NumPy's, SciPy's, JAX's (their
    versions), the standard library's (Python's version)."""
    top = (module or "").partition(".")[0]
    return top in ("sailsim", *VERSIONED) or top in sys.stdlib_module_names


#: CPython's flag of a class made at run time (a ``class`` statement), not one of compiled code's.
_HEAP_TYPE = 1 << 9


def _python_class(cls) -> bool:
    """Whether ``cls`` is a class statement's, in Python source (``__main__``, or a module of a ``.py``
    file): all that it holds is in its attributes and its objects' fields."""
    module = sys.modules.get(cls.__module__)
    path = getattr(module, "__file__", None)
    return bool(cls.__flags__ & _HEAP_TYPE) and (
        cls.__module__ == "__main__" or isinstance(path, str) and path.endswith(".py"))


def _names_read(code) -> set:
    """The names that ``code`` and the code nested in it look up (globals, attributes)."""
    names = set(code.co_names)
    for constant in code.co_consts:
        if isinstance(constant, types.CodeType):
            names |= _names_read(constant)
    return names


def describe(obj, imported: bool = False):
    """A plain, repr-stable description of ``obj``: equal descriptions, equal values (numbers exactly, arrays
    by their bytes, functions and classes of sailsim and of the versioned packages by where they are
    defined, local functions by their code too, the user's own functions, classes and objects by their
    contents); :class:`Foreign` for what it cannot vouch for.  ``imported``: ``obj`` is a sailsim module's
    global or a class attribute there, which may be a module, class or function of another installed
    package that sailsim imports (gymnasium's ``FuncEnv``, say): then known by its name and its package's
    version (but not such a thing inside it: a module of the user's registered as a foil model is
    Foreign)."""
    return _Describer(obj if imported else None).of(obj)


_SLOTS = (types.WrapperDescriptorType, types.MethodDescriptorType, types.ClassMethodDescriptorType,
          types.GetSetDescriptorType, types.MemberDescriptorType)


class _Describer:
    def __init__(self, imported):
        self.imported, self.seen = imported, set()  # imported: the global whose own name may be foreign
        self.own = 0  # how deep in the user's code the description is

    def versioned(self, obj) -> bool:
        """Whether ``obj`` is ``imported`` (a sailsim global) from an installed package of another name,
        known by its name and version."""
        module = getattr(obj, "__module__", None) or getattr(obj, "__name__", "")
        return obj is self.imported and bool(_version(module.partition(".")[0]))

    def named(self, obj):
        """A class or function by ``(module, qualified name)``, found under that name."""
        module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
        if not isinstance(module, str) or not isinstance(qualname, str) or "<" in qualname:
            raise Foreign(obj)
        if not _allowed(module):
            if not self.versioned(obj):
                raise Foreign(obj)
            return module, qualname, _version(module.partition(".")[0])
        if module.startswith("sailsim"):  # the one in the files, not a class made at run time
            found = sys.modules.get(module)
            for name in qualname.split("."):
                found = getattr(found, name, None)
            if found is not obj and getattr(found, "__func__", None) is not obj:
                raise Foreign(obj)
        return module, qualname

    def code(self, code):
        """A function's code: its bytecode, names and constants (nested code too)."""
        return (code.co_code.hex(), code.co_names, code.co_varnames, code.co_freevars, code.co_cellvars,
                tuple(self.code(c) if isinstance(c, types.CodeType) else self.of(c) for c in code.co_consts))

    def kind(self, cls):
        """A class by its name where it is in the packages the key knows, else by its contents."""
        return self.named(cls) if _allowed(cls.__module__) or self.versioned(cls) else self.of(cls)

    def by_contents(self, function, own: bool):
        """``function`` by its code, defaults and closure; ``own`` (the user's: their module's state is in no
        other part of the key), the globals it names too, described as the user's code."""
        of, found = self.of, function.__globals__
        self.own += own
        try:
            return ("function", function.__module__, function.__qualname__, self.code(function.__code__),
                    of(function.__defaults__), of(function.__kwdefaults__),
                    of([cell.cell_contents for cell in function.__closure__ or ()]),
                    tuple((name, of(found[name])) for name in sorted(_names_read(function.__code__))
                          if own and name in found))
        finally:
            self.own -= own

    def own_class(self, cls):
        """A class of the user's: its metaclass, bases and attributes (methods by their code)."""
        if not _python_class(cls):
            raise Foreign(cls)
        self.own += 1
        try:
            members = vars(cls)
            return ("own class", cls.__module__, cls.__qualname__, self.of(type(cls)),
                    tuple(map(self.of, cls.__bases__)),
                    tuple((name, self.of(members[name])) for name in sorted(members) if name not in _HIDDEN))
        finally:
            self.own -= 1

    def of(self, obj):
        if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
            return type(obj).__name__, repr(obj)
        if isinstance(obj, np.dtype):
            return "dtype", obj.str
        if isinstance(obj, np.ufunc):  # NumPy's, or one of np.frompyfunc (of a function in the files)
            return "ufunc", obj.__name__, obj.nin, obj.nout
        if isinstance(obj, (np.ndarray, np.generic)) or type(obj).__module__.partition(".")[0] in (
                "jax", "jaxlib") and not isinstance(obj, type) and not callable(obj):  # a JAX array
            array = np.asarray(obj)
            if array.dtype.hasobject:
                raise Foreign(obj)
            digest = hashlib.sha256(np.ascontiguousarray(array)).hexdigest()
            return "array", array.dtype.str, array.shape, digest
        if id(obj) in self.seen:
            return ("cycle",)
        self.seen.add(id(obj))
        try:
            return self.walked(obj)
        finally:
            self.seen.discard(id(obj))

    def walked(self, obj):
        of = self.of
        if isinstance(obj, enum.Enum):  # a constant, of any package (gymnasium's AutoresetMode)
            kind = type(obj)
            return "enum", kind.__module__, kind.__qualname__, _version(kind.__module__.partition(".")[0]), \
                obj.name, of(obj.value)
        if isinstance(obj, tuple):
            return "tuple", self.kind(type(obj)), tuple(map(of, obj))
        if isinstance(obj, list):
            return "list", tuple(map(of, obj))
        if isinstance(obj, (set, frozenset)):
            return "set", tuple(sorted(map(of, obj), key=repr))
        if isinstance(obj, dict):
            items = sorted(((of(k), of(v)) for k, v in obj.items()), key=repr)
            return "dict", self.kind(type(obj)), tuple(items)
        if isinstance(obj, types.ModuleType):
            if not _allowed(obj.__name__) and not self.versioned(obj):
                raise Foreign(obj)
            return "module", obj.__name__, _version(obj.__name__.partition(".")[0])
        if isinstance(obj, functools.partial):
            return "partial", of(obj.func), of(obj.args), of(obj.keywords)
        if isinstance(obj, types.MethodType):
            return "method", of(obj.__self__), of(obj.__func__)
        if isinstance(obj, types.BuiltinMethodType) and not isinstance(obj.__self__, (types.ModuleType,
                                                                                      type(None))):
            return "builtin method", of(obj.__self__), obj.__name__  # tuple.__new__, a list's append
        if isinstance(obj, (staticmethod, classmethod)):
            return type(obj).__name__, of(obj.__func__)
        if isinstance(obj, _SLOTS):
            return "slot", of(obj.__objclass__), obj.__name__  # object.__hash__, a __slots__ member
        if isinstance(obj, property):
            return "property", of(obj.fget), of(obj.fset)
        if isinstance(obj, types.FunctionType):
            module, qualname = obj.__module__ or "", obj.__qualname__
            if not (_allowed(module) or module.startswith("namedtuple_")):  # namedtuple's own __new__
                return ("function", *self.named(obj)) if self.versioned(obj) else self.by_contents(obj, True)
            if "<" not in qualname:  # in the files under its name (a decorator's closure holds a memo)
                return "function", module, qualname, of(obj.__defaults__), of(obj.__kwdefaults__)
            # a local function (a closure, or what dataclass and namedtuple write): its code and closure too
            return self.by_contents(obj, False)
        if not isinstance(obj, type) and callable(obj) and hasattr(obj, "__wrapped__"):  # functools.cache
            return "wrapped", type(obj).__module__, type(obj).__qualname__, of(obj.__wrapped__)
        if isinstance(obj, type) and not (_allowed(obj.__module__) or self.versioned(obj)):
            return self.own_class(obj)
        if isinstance(obj, type) or callable(obj) and hasattr(obj, "__qualname__"):
            return ("named", *self.named(obj))  # a class, a builtin, a ufunc, a jax.numpy function
        if isinstance(obj, re.Pattern):
            return "pattern", obj.pattern, obj.flags
        module, qualname = type(obj).__module__, type(obj).__qualname__
        own = not module.startswith("sailsim")
        if not own or not _allowed(module) and _python_class(type(obj)):  # a dataclass, a controller
            slots = [name for cls in type(obj).__mro__ for name in getattr(cls, "__slots__", ())]
            fields = {name: getattr(obj, name) for name in slots if hasattr(obj, name)}
            fields.update(getattr(obj, "__dict__", {}))
            for memo in getattr(type(obj), "_MEMOS", ()):
                fields.pop(memo, None)
            self.own += own
            try:
                return "object", self.named(type(obj)) if not own else of(type(obj)), of(fields)
            finally:
                self.own -= own
        if isinstance(obj, _FIELD):
            return "field", of(obj.__reduce__()[1])  # a named tuple's field: its index and docstring
        if (module.partition(".")[0] in sys.stdlib_module_names or self.versioned(obj)) and (
                not self.own or _module_global(obj, module)):
            # a lock, a logger, a sentinel (the user's code may hold only a module's own, as dataclasses')
            return "opaque", module, qualname
        raise Foreign(obj)


#: The class of a named tuple's fields (``collections``' own, in C).
_FIELD = type(collections.namedtuple("_", "x").x)


def _module_global(obj, module: str) -> bool:
    """Whether ``obj`` is one of the globals of the module ``module`` (a sentinel such as ``MISSING``)."""
    return any(value is obj for value in getattr(sys.modules.get(module), "__dict__", {}).values())


_HIDDEN = frozenset({"__builtins__", "__cached__", "__doc__", "__file__", "__loader__", "__spec__",
                     "__package__", "__path__", "__annotations__", "__dict__", "__weakref__", "__module__",
                     "__qualname__", "__firstlineno__", "__static_attributes__", "__dataclass_fields__",
                     "__dataclass_params__", "__match_args__", "__orig_bases__", "__parameters__",
                     "__slotnames__", "__warningregistry__", "_abc_impl"})
# (copyreg, warnings: notes made at run time; abc: its cache of subclass checks)


#: sailsim's modules whose code no stored program runs (the command line, the server, the plots, the
#: sweeps' workers and formats) or that need an optional package (the environments: their programs give
#: their modules' state in their parts, :func:`module_states`).  Left out of :func:`_sailsim_state`, so that
#: what a process has loaded of them does not change the key.
UNTRACED = ("sailsim.__main__", "sailsim.cli", "sailsim.serve", "sailsim.envs", "sailsim.plot",
            "sailsim.animate", "sailsim.analysis.sweep_dask", "sailsim.analysis.sweep_formats")


@functools.cache
def _module_names(prefix: str = "sailsim") -> tuple[str, ...]:
    """The names of the package's modules under ``prefix`` (from its files), UNTRACED ones aside unless
    under ``prefix``."""
    names = []
    for directory, folders, files in os.walk(PACKAGE):
        folders[:] = [f for f in folders if f != "__pycache__"]
        relative = os.path.relpath(directory, PACKAGE)
        package = "sailsim" if relative == os.curdir else "sailsim." + relative.replace(os.sep, ".")
        names += [package if f == "__init__.py" else f"{package}.{f[:-3]}" for f in files
                  if f.endswith(".py")]
    return tuple(sorted(name for name in names if (name == prefix or name.startswith(prefix + "."))
                        and (prefix != "sailsim" or not name.startswith(UNTRACED))))


def _modules(prefix: str = "sailsim") -> list:
    """``(name, module or None)`` of :func:`_module_names`, each imported if it is not yet (None where it
    cannot be: an optional package missing)."""
    modules = []
    for name in _module_names(prefix):
        module = sys.modules.get(name)
        if module is None:
            try:
                module = importlib.import_module(name)
            except ImportError:
                pass
        modules.append((name, module))
    return modules


def module_states(prefix: str) -> tuple:
    """The state of sailsim's modules under ``prefix`` (each imported), as :func:`_sailsim_state` describes
    it: for a program whose code is in UNTRACED modules, in its parts."""
    return tuple(_module_state(name, module) for name, module in _modules(prefix))


def attribute_digests(prefix: str = "sailsim") -> list[tuple[str, str, str]]:
    """``(module, global, digest of its description)`` of :func:`module_states`: to find which global two
    processes describe differently."""
    return [(name, attribute, hashlib.sha256(repr(value).encode()).hexdigest()[:16])
            for name, state in module_states(prefix) for attribute, value in state]


def _module_state(name: str, module) -> tuple:
    """A module's globals, a class defined there by its attributes (methods included), by :func:`describe`;
    its ``_MEMOS`` (caches) left out."""
    if module is None:
        return name, (("(unavailable)", ("bool", "True")),)
    memos = getattr(module, "_MEMOS", ())
    state = []
    for attribute, value in sorted(vars(module).items()):
        if attribute in _HIDDEN or attribute in memos or _submodule(value):
            continue
        if isinstance(value, type) and value.__module__ == name:
            members = sorted((m, x) for m, x in vars(value).items() if m not in _HIDDEN)
            state.append((attribute, tuple((m, describe(x, imported=True)) for m, x in members)))
        else:
            state.append((attribute, describe(value, imported=True)))
    return name, tuple(state)


def _submodule(value) -> bool:
    """Whether ``value`` is one of sailsim's modules (a package's attribute once its module is imported, an
    imported module): described on its own, or UNTRACED."""
    return isinstance(value, types.ModuleType) and value.__name__.startswith("sailsim")


def _sailsim_state() -> str:
    """A digest of sailsim's files and of the state of its modules (UNTRACED aside, each imported), by
    :func:`_module_state`.  Described again when what :func:`_shallow` sees has changed (a global, a
    registry's entry or a class attribute replaced)."""
    modules = _modules()
    view = _shallow(modules)
    last_view, last = _STATE
    if len(view) == len(last_view) and all(a is b for a, b in zip(view, last_view)):
        return last
    state = tuple(_module_state(name, module) for name, module in modules)
    _STATE[:] = view, hashlib.sha256(repr((_sources(), state)).encode()).hexdigest()
    return _STATE[1]


#: This module's caches, left out of the key (as every sailsim module's and class's ``_MEMOS``), and where
#: the package is (its files' contents are in the key, not the path of a checkout).
_MEMOS = ("_STATE", "PACKAGE")

#: The last :func:`_shallow` view (its objects held, so that none of their ids is reused) and its digest.
_STATE: list = [(), ""]


def _shallow(modules) -> list:
    """The objects of the ``modules``' globals, and of those globals that are containers (a registry) or
    classes defined there, one level down."""
    view = []
    for name, module in modules:
        memos = getattr(module, "_MEMOS", ())
        for attribute, value in vars(module).items() if module is not None else ():
            if attribute in memos or _submodule(value):
                continue
            view.append(value)
            if isinstance(value, dict):
                view.extend(value.values())
            elif isinstance(value, (list, tuple)):
                view.extend(value)
            elif isinstance(value, type) and value.__module__ == name:
                view.extend(vars(value).values())
    return view


@functools.cache
def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except (importlib.metadata.PackageNotFoundError, ValueError):
        return ""


@functools.cache
def _sources(root: str | None = None) -> str:
    """A digest of every file under ``root`` (by default the package: its code and data), bytecode caches
    aside."""
    root = root or PACKAGE
    paths = []
    for directory, folders, files in os.walk(root):
        folders[:] = [f for f in folders if f != "__pycache__"]
        paths += [os.path.join(directory, f) for f in files if not f.endswith((".pyc", ".pyo"))]
    digest = hashlib.sha256()
    for path in sorted(paths):
        digest.update(os.path.relpath(path, root).encode() + b"\0")
        with open(path, "rb") as content:
            digest.update(hashlib.sha256(content.read()).digest())
    return digest.hexdigest()


def _context(jax) -> tuple:
    """The versions, JAX settings and backend that a traced program depends on."""
    import jaxlib
    import scipy

    settings = tuple(sorted((name, repr(getattr(jax.config, name, value))) for name, value in
                            jax.config.values.items() if not _UNTRACED.search(name)))
    return (sys.version, np.__version__, scipy.__version__, jax.__version__, jaxlib.__version__, settings,
            os.environ.get("XLA_FLAGS", ""), jax.default_backend())

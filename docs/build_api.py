"""Build the API reference (HTML, from the docstrings) with pdoc; any warning is an error.

    python docs/build_api.py [--out build/api]

Documents ``sailsim`` and every module under it; prints each warning pdoc gives (a docstring it
cannot render, an annotation it cannot resolve) and exits 1 when there is one.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import typing
import warnings
from pathlib import Path


def modules() -> list[str]:
    """``sailsim`` and its top-level modules and packages (pdoc walks the packages itself).  The package's
    names, imported on first use, are imported here, so that pdoc finds them in its namespace."""
    import sailsim

    for name in sailsim.__all__:
        getattr(sailsim, name)

    names = [m.name for m in pkgutil.iter_modules(sailsim.__path__, "sailsim.")]
    return ["sailsim"] + [name for name in names if name != "sailsim.__main__"]


def resolve_named_tuples(names: list[str]) -> None:
    """Give each NamedTuple's constructor its field types as objects: with postponed annotations (``from
    __future__ import annotations``) they are strings, which pdoc evaluates in the namespace that
    ``typing.NamedTuple`` made the constructor in, not the class's module, and so cannot resolve."""
    for name in names:
        package = importlib.import_module(name)
        paths = getattr(package, "__path__", None)
        inner = [m.name for m in pkgutil.walk_packages(paths, f"{name}.")] if paths else []
        modules = [package] + [importlib.import_module(m) for m in inner if not m.endswith("__main__")]
        for module in modules:
            for cls in vars(module).values():
                if isinstance(cls, type) and issubclass(cls, tuple) and hasattr(cls, "_fields"):
                    hints = typing.get_type_hints(cls)
                    cls.__new__.__annotations__ = {f: hints[f] for f in cls._fields if f in hints}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build sailsim's API reference with pdoc.")
    parser.add_argument("--out", default="build/api", help="output directory (default: build/api)")
    args = parser.parse_args(argv)
    try:
        import pdoc
    except ImportError:
        print("build_api: needs pdoc: pip install 'sailsim[docs]'", file=sys.stderr)
        return 2
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.render.configure(docformat="restructuredtext", footer_text="sailsim")
        resolve_named_tuples(modules())
        pdoc.pdoc(*modules(), output_directory=Path(args.out))
    messages = sorted({str(w.message) for w in caught})
    for message in messages:
        print(f"build_api: warning: {message}", file=sys.stderr)
    print(f"build_api: wrote {args.out}/index.html, {len(messages)} warnings")
    return 1 if messages else 0


if __name__ == "__main__":
    sys.exit(main())

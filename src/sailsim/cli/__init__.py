"""The ``sailsim`` command: a thin shell that parses, calls the library and prints.

Exit status: 0 on success, 1 when a run failed (solver failure; what was computed is still
written), 2 on bad input (one line on stderr naming the file, the field, the value and the unit).
Each subcommand lives in its own module with ``add_parser(subparsers)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
import warnings

__all__ = ["main"]

#: The subcommand modules, in the order ``sailsim --help`` lists them.
COMMANDS = ["simulate", "step_response", "polar", "reproduce", "sweep", "serve"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="sailsim", description="Model, simulate and control robotic sailboats (Saoud et al.).")
    parser.add_argument("--version", action="version", version=f"sailsim {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f".{name}", __name__).add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``sailsim`` with ``argv`` (default: ``sys.argv[1:]``) and return the exit status.

    A Ctrl-C (or a SIGTERM, as ``timeout`` sends) at any moment, the imports included, is one line and exit
    130, after what the run computed is written where the command can; NumPy's warnings about overflow or
    invalid values are not printed (a run that goes non-finite stops and says so itself)."""
    on_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, signal.default_int_handler) if on_main_thread else None
    try:
        return _main(argv)
    finally:
        if on_main_thread:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str] | None) -> int:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            import numpy as np

            from ..io import InputError

            with np.errstate(all="ignore"):
                args = build_parser().parse_args(argv)
                try:
                    return args.run(args)
                except InputError as error:
                    print(f"sailsim: error: {error}", file=sys.stderr)
                    return 2
                except OSError as error:
                    where = f"{error.filename}: " if error.filename else ""
                    print(f"sailsim: error: {where}{error.strerror or error}", file=sys.stderr)
                    return 2
    except KeyboardInterrupt:
        print("sailsim: interrupted", file=sys.stderr)
        return 130

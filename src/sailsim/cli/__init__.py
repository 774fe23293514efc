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

    A Ctrl-C (or a SIGTERM, as ``timeout`` sends) at any moment is one line and exit 130, after what the
    run computed is written where the command can.  While NumPy, SciPy and the subcommands are imported,
    the signal is held until the imports are done (an import interrupted half-way can swallow the
    interrupt or break a later import).  A signal that the process started with ignored (a shell's
    background job ignores SIGINT) stays ignored throughout.  NumPy's warnings about overflow or invalid
    values are not printed (a run that goes non-finite stops and says so itself)."""
    if threading.current_thread() is not threading.main_thread():  # signals are the main thread's
        return _run(_parser(), argv)
    held: list[int] = []
    previous = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    handled = [signum for signum, handler in previous.items() if handler is not signal.SIG_IGN]
    for signum in handled:
        signal.signal(signum, lambda signum, frame: held.append(signum))
    try:
        parser = _parser()
    finally:
        signal.signal(signal.SIGINT, previous[signal.SIGINT])
        if signal.SIGTERM in handled:
            signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        if held:
            raise KeyboardInterrupt
        return _run(parser, argv)
    except KeyboardInterrupt:
        print("sailsim: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous[signal.SIGTERM])


def _parser() -> argparse.ArgumentParser:
    import numpy  # noqa: F401  (the slow imports, here, while a signal is held)
    import scipy.integrate  # noqa: F401  (which sailsim itself imports at a scipy run's start)

    return build_parser()


def _run(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    import numpy as np

    from ..io import InputError

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        args = parser.parse_args(argv)
        try:
            return args.run(args)
        except InputError as error:
            print(f"sailsim: error: {error}", file=sys.stderr)
            return 2
        except OSError as error:
            where = f"{error.filename}: " if error.filename else ""
            print(f"sailsim: error: {where}{error.strerror or error}", file=sys.stderr)
            return 2

"""Command-line values shared by the subcommands: number lists, the boat and the model."""

from __future__ import annotations

import argparse

from ..io import load_boat
from ..presets import DEFAULT_BOAT
from ..scenario import MODELS

__all__ = ["float_list", "positive", "add_boat_and_model", "boat_of"]


def float_list(text: str) -> list[float]:
    """``"3,5,7"`` -> ``[3.0, 5.0, 7.0]`` (an argparse ``type``)."""
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not all(v == v and abs(v) != float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return values


def positive(text: str) -> float:
    """A finite number > 0 (an argparse ``type``)."""
    values = float_list(text)
    if len(values) != 1 or values[0] <= 0:
        raise argparse.ArgumentTypeError(f"expected one number > 0, got {text!r}")
    return values[0]


def add_boat_and_model(parser) -> None:
    """``--model`` and ``--boat FILE`` (default: the default boat)."""
    parser.add_argument("--model", choices=MODELS, default="3dof", help="model (default: 3dof)")
    parser.add_argument("--boat", metavar="FILE", help="boat file (TOML; default: the default boat)")


def boat_of(args):
    """The boat of ``--boat`` (validated; a bad file raises :class:`sailsim.io.InputError`)."""
    return DEFAULT_BOAT if args.boat is None else load_boat(args.boat)

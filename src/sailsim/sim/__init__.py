"""Simulation: one boat with scipy (:func:`simulate`); results as values (:class:`Result`)."""

from .result import Result
from .single import simulate

__all__ = ["Result", "simulate"]

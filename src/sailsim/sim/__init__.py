"""Simulation: one boat with scipy (:func:`simulate`), many with fixed steps (:func:`simulate_batch`);
results as values (:class:`Result`, :class:`BatchResult`)."""

from .batch import BatchResult, broadcast_boat, simulate_batch, stack_boats
from .result import Result
from .single import simulate

__all__ = ["Result", "simulate", "BatchResult", "simulate_batch", "stack_boats", "broadcast_boat"]

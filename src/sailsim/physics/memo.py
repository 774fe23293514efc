"""Memoization of pure functions of large immutable arguments by their identity.

:func:`by_identity` caches ``function(*args)`` under the identities of its arguments (the values of
numbers), holding the arguments so that an identity is never reused while cached: looking a result up
costs no hashing of the arguments' contents (a table of 117 floats, a foil dataclass), which matters when
the lookup happens at every call of a kernel.  Only for functions of immutable arguments (tuples, frozen
dataclasses of them, numbers, read-only NumPy arrays): the result is a function of the values, the
identity only finds it fast.  Arguments that may change under one identity (a writeable NumPy array, an
array of another namespace, JAX's, traced or not; or a tuple holding one) are not cached: the function is
called.  The engines' held commands and constant winds are read-only arrays of their own.
"""

from __future__ import annotations

import functools
from collections import OrderedDict

import numpy as np

__all__ = ["by_identity"]


def _changeable(a) -> bool:
    """Whether ``a`` is, or is a tuple that holds, an array that may change under one identity: a writeable
    NumPy array, or an array of another namespace (a JAX tracer's identity means nothing once its trace has
    ended)."""
    if isinstance(a, tuple):
        return any(_changeable(x) for x in a)
    if type(a) is np.ndarray:
        return a.flags.writeable
    return hasattr(a, "__array_namespace__") and not isinstance(a, np.generic)  # NumPy's scalars cannot


def by_identity(maxsize: int = 32):
    """A decorator: ``function(*args)`` cached by the identities of ``args`` (numbers by value)."""

    def decorate(function):
        cache: OrderedDict = OrderedDict()

        @functools.wraps(function)
        def cached(*args):
            key = tuple(a if isinstance(a, (int, float)) else id(a) for a in args)
            entry = cache.get(key)
            if entry is not None and all(x is y or x == y for x, y in zip(entry[0], args)):
                # cached only when nothing could change (checked below, once); an array made writeable since
                if not any(type(a) is np.ndarray and a.flags.writeable for a in args):
                    return entry[1]
            if any(_changeable(a) for a in args):  # a walk of every tuple's items: only on a miss
                return function(*args)
            result = function(*args)
            cache[key] = (args, result)
            if len(cache) > maxsize:
                cache.popitem(last=False)
            return result

        cached.cache_clear = cache.clear
        return cached

    return decorate

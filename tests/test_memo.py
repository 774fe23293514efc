"""Memoization by identity (sailsim.physics.memo): a result is reused only while its arguments cannot
change."""

import numpy as np

from sailsim.physics.memo import by_identity


def counted():
    calls = []

    @by_identity(maxsize=4)
    def total(values, scale):
        calls.append(1)
        return float(np.sum(values)) * scale

    return total, calls


def test_read_only_arrays_and_tuples_are_computed_once_per_object():
    total, calls = counted()
    table = np.arange(4.0)
    table.flags.writeable = False
    numbers = tuple(range(721))
    assert total(table, 2.0) == total(table, 2.0) == 12.0
    assert total(numbers, 1.0) == total(numbers, 1.0) == float(sum(numbers))
    assert len(calls) == 2
    assert total(table, 3.0) == 18.0  # another number: another entry
    assert len(calls) == 3
    scalars = tuple(np.linspace(0.0, 1.0, 721))  # NumPy's float64 scalars (a table made from an array)
    assert total(scalars, 1.0) == total(scalars, 1.0)
    assert len(calls) == 4


def test_what_may_change_is_computed_at_every_call():
    total, calls = counted()
    table = np.arange(4.0)
    assert total(table, 1.0) == 6.0
    table[0] = 10.0
    assert total(table, 1.0) == 16.0
    frozen = np.arange(4.0)
    frozen.flags.writeable = False
    assert total(frozen, 1.0) == 6.0
    frozen.flags.writeable = True  # made writeable after it was cached: no longer served from the cache
    frozen[0] = 10.0
    assert total(frozen, 1.0) == 16.0
    assert total((frozen,), 1.0) == 16.0  # a tuple that holds a writeable array
    frozen[0] = 20.0
    assert total((frozen,), 1.0) == 26.0
    assert len(calls) == 6

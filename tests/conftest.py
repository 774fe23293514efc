"""Shared fixtures: the default boat, a boat with isotropic added mass, and small helpers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sailsim.params import Environment
from sailsim.presets import DEFAULT_BOAT


@pytest.fixture
def boat():
    return DEFAULT_BOAT


@pytest.fixture
def env():
    return Environment()


def with_hull(boat, **changes):
    """``boat`` with some hull fields replaced."""
    return dataclasses.replace(boat, hull=dataclasses.replace(boat.hull, **changes))


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

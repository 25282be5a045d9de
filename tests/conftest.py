"""Shared fixtures: a seeded Generator (the only entropy in tests)."""

import numpy as np
import pytest


@pytest.fixture
def rng():
    """A numpy Generator seeded with a constant, so every test is reproducible."""
    return np.random.default_rng(20151115)

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest

import twolink_ctl as tc

#: Every registered law: a law added to the registry is tested without editing a list.
LAW_NAMES = tuple(tc.LAWS)


@pytest.fixture(scope="session")
def default_results():
    """Each law simulated once on the default scenario (shared: ~1.5 s each)."""
    return {law: tc.simulate(law) for law in LAW_NAMES}


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

import os
import signal

os.environ.setdefault("MPLBACKEND", "Agg")

# A background job of a non-interactive shell (nohup, `cmd &`) starts with
# SIGINT (and SIGHUP) ignored, and the commands the tests start would
# inherit that and, rightly, keep ignoring them.  The signal tests need what
# a terminal gives: Python's own Ctrl-C handler (which children do not
# inherit: they start with the default) and the default SIGHUP.
signal.signal(signal.SIGINT, signal.default_int_handler)
if hasattr(signal, "SIGHUP"):
    signal.signal(signal.SIGHUP, signal.SIG_DFL)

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

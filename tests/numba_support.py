"""A fixture for the SPH tests: numba's parallel kernels on one thread for a test module."""

from __future__ import annotations

import numba
import pytest


@pytest.fixture(scope="module")
def one_numba_thread():
    """Worlds of a few hundred to a few thousand particles: one thread is as fast, and on a machine shared by
    other work far faster (each parallel kernel launch waits for every thread to be scheduled); the results
    do not depend on it (the SPH is bit-reproducible across thread counts)."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(threads)

import numpy as np
import pytest

from dem.geometry import u_particle
from dem.study import pack_study


@pytest.fixture(scope="session")
def small_packing():
    """A quick packing (l/w = 0.34) in a reduced box, shared by several tests."""
    shape = u_particle(0.34)
    return shape, pack_study(shape, seed=7, lx=40.0, ly=40.0, height=30.0, max_fail=2000)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)

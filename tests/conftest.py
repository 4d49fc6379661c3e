import numpy as np
import pytest

import fake_liggghts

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


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """The stand-in binary (tests/fake_liggghts.py) as $DEM_LIGGGHTS; returns its log file."""
    exe = fake_liggghts.install(tmp_path / "bin")
    log = tmp_path / "fake.log"
    monkeypatch.setenv("DEM_LIGGGHTS", str(exe))
    monkeypatch.setenv("FAKE_LIGGGHTS_LOG", str(log))
    monkeypatch.delenv("DEM_TEMPLATES", raising=False)
    return log

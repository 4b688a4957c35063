"""Shared fixtures."""

from __future__ import annotations

import os

# One BLAS thread: the tests' matrices are tiny, and on a 2-core machine OpenBLAS's thread pool
# only fights the test process for the cores (H∞ synthesis slows down 10-100×). Set before
# NumPy loads its BLAS; CI exports the same.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pytest

from roboctl.models import BUILTIN_ROBOTS, RobotModel, load_robot

ROBOTS = tuple(BUILTIN_ROBOTS)


@pytest.fixture(params=ROBOTS)
def robot_name(request: pytest.FixtureRequest) -> str:
    """Each built-in robot in turn."""
    return str(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every random test is reproducible."""
    return np.random.default_rng(20261214)


def random_configuration(model: RobotModel, rng: np.random.Generator) -> np.ndarray:
    """A configuration inside the joint limits (within ±π where a joint is unlimited)."""
    lo = np.maximum(model.limits.position_min, -np.pi)
    hi = np.minimum(model.limits.position_max, np.pi)
    return rng.uniform(lo, hi)


@pytest.fixture
def panda() -> RobotModel:
    """The Panda model."""
    return load_robot("panda")

"""Shared fixtures of the calibration tests (small, seeded problems)."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.simulate import tracker_measurements
from plant.catalog import load_robot


@pytest.fixture(scope="session")
def kr5():
    return load_robot("kr5_arc")


@pytest.fixture(scope="session")
def kr5_true():
    return load_robot("kr5_arc_true")


@pytest.fixture(scope="session")
def kr5_poses(kr5):
    return kr5.random_configurations(40, np.random.default_rng(2024))


@pytest.fixture(scope="session")
def kr5_noise_free(kr5_true, kr5_poses):
    return tracker_measurements(kr5_true, kr5_poses, 0.0, np.random.default_rng(0))

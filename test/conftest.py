"""Shared fixtures: fixed seeds and the two standard subjects."""
import numpy as np
import pytest

from exo_rmrctc.core import LowerLimbModel
from exo_rmrctc.core import Subject
from exo_rmrctc.core.kinematics import position_limits


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


@pytest.fixture(scope='session')
def paper_model():
    return LowerLimbModel(Subject.paper())


@pytest.fixture(scope='session')
def tall_model():
    return LowerLimbModel(Subject.from_weight_height(weight_lb=200, height_in=75))


def random_pose(rng):
    lower, upper = position_limits()
    return rng.uniform(lower, upper)

"""The workspace the tuning tests check gains over: the paper's subject on the protocol's
poses, as config/default.yaml's gains were designed for."""
import pytest

from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.trajectory import scenario
from exo_rmrctc.core.tuning.workspace import design_workspace


@pytest.fixture(scope='module')
def workspace():
    return design_workspace(Subject.paper(), [scenario('sequential'), scenario('simultaneous')])

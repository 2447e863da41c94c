"""Random poses for the model tests. A module of its own, not the root conftest: pytest keeps
one module called `conftest` at a time, the one it imported last, so `from conftest import`
in test/core broke whenever test/processes was named on the command line too."""
from exo_rmrctc.core.model.kinematics import position_limits


def random_pose(rng):
    """A pose drawn uniformly within the ranges of motion (rad)."""
    lower, upper = position_limits()
    return rng.uniform(lower, upper)

"""Pure numerical core: numpy and numba only, never rclpy, message types or matplotlib."""
from exo_rmrctc.core.model.anthropometry import Segment
from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.model.friction import FrictionModel
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import JOINTS

__all__ = ['FrictionModel', 'JOINT_NAMES', 'JOINTS', 'LowerLimbModel', 'Segment', 'Subject']

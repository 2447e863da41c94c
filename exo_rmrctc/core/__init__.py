"""Pure numerical core: numpy and numba only, never rclpy, message types or matplotlib."""
from exo_rmrctc.core.anthropometry import Segment
from exo_rmrctc.core.anthropometry import Subject
from exo_rmrctc.core.dynamics import LowerLimbModel
from exo_rmrctc.core.friction import FrictionModel
from exo_rmrctc.core.kinematics import JOINT_NAMES
from exo_rmrctc.core.kinematics import JOINTS

__all__ = ['FrictionModel', 'JOINT_NAMES', 'JOINTS', 'LowerLimbModel', 'Segment', 'Subject']

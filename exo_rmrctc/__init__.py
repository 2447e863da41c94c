"""exo_rmrctc: RMRCTC for a 7-DOF lower-limb exoskeleton (model, controllers, ROS 2 graph)."""
__version__ = '0.1.0'

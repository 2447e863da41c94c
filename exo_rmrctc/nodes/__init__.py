"""ROS 2 nodes: thin wrappers of the core, one Node subclass per file, `main` at the bottom."""

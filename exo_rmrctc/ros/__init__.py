"""The ROS 2 machinery the nodes stand on: parameters from the tables, the process main, the
1 kHz inputs' wait set, a container's in-process bus, scheduling, diagnostics and the e-stop."""

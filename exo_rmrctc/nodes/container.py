"""container: several of the graph's nodes in one process, as a ROS 2 component container.

    container plant_simulator joint_controller model_node [--no-bus] --ros-args --params-file FILE

Each node is the class its own executable runs, with the same name, parameters and topics;
they share one interpreter, one executor and one DDS participant, and the topics they
publish to each other go through the container's bus (ros/local_bus.py) instead of DDS.
Outside subscribers see the same graph and every message; a publisher outside the container
of a topic the container publishes itself is reported, not heard; --no-bus delivers through
DDS instead, as separate processes would, at the cost of the bus's savings. Parameters
given with `-p` reach every node of the container: per-node values belong in a parameter
file section.
"""
import sys

from rclpy.utilities import remove_ros_args

from exo_rmrctc.io import node_table
from exo_rmrctc.ros.run import node_help
from exo_rmrctc.ros.run import run_nodes

NODES = sorted(spec.name for spec in node_table.GRAPH + node_table.TOOLS)


def main(args=None):
    argv = sys.argv if args is None else args
    names = remove_ros_args(argv)[1:]
    bus = '--no-bus' not in names
    names = [n for n in names if n != '--no-bus']
    if {'-h', '--help'} & set(names):
        chosen = [n for n in names if n in NODES]
        print(__doc__.strip() if not chosen else
              node_help([node_table.node(n) for n in chosen], ['--help']))
        return 0
    if not names or len(set(names)) != len(names):
        print(f'usage: container NODE [NODE ...] [--no-bus] [--ros-args ...]; NODE one of '
              f'{sorted(NODES)}, each at most once (nodes: {names})', file=sys.stderr)
        return 2
    try:
        classes = [node_table.node(name).load() for name in names]
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    return run_nodes(classes, argv, bus=bus)


if __name__ == '__main__':
    raise SystemExit(main())

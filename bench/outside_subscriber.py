"""A normal-priority rclpy node outside the graph, as a user's tool would subscribe:
counts /joint_states through the executor for --seconds after the first one, then prints
`received N in S s`. Run in the graph's domain (bench_graph.py)."""
import argparse
import time

import rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--wait', type=float, default=120.0)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('outside_subscriber')
    stamps = []
    node.create_subscription(JointState, '/joint_states',
                             lambda _m: stamps.append(time.monotonic()), qos_profile_sensor_data)
    end = time.monotonic() + args.wait
    while not stamps and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    start = time.monotonic()
    while time.monotonic() - start < args.seconds:
        rclpy.spin_once(node, timeout_sec=0.1)
    n = sum(1 for t in stamps if start <= t < start + args.seconds)
    print(f'received {n} in {args.seconds:g} s', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()

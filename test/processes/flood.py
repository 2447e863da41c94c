"""Garbage on every topic the graph subscribes to, at several kHz (test_faults.py).

Waits for the plant's /joint_states, then publishes for --seconds, round robin, every kind
of bad message each node must drop, and writes {topic: {reason: count}} to --out. Run as
its own process, in the graph's domain.
"""
import argparse
import json
import math
import time

import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.io.topics import JOINT_STATES
from exo_rmrctc.ros.qos import qos_profile

QOS = qos_profile(JOINT_STATES)

NAMES = list(JOINT_NAMES)


def state(names, q, qd, now_ns):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
    msg.name, msg.position, msg.velocity, msg.effort = names, q, qd, []
    return msg


def array(data):
    msg = Float64MultiArray()
    msg.data = [float(x) for x in data]
    return msg


def kinds(now):
    """(topic, reason, message) for every kind of garbage, built at wall time `now` (s)."""
    z7, nan, inf = [0.0] * 7, math.nan, math.inf
    ns = int(now * 1e9)
    return [
        ('/effort_controller/commands', 'non_finite', array([nan] * 7)),
        ('/effort_controller/commands', 'non_finite', array([inf] + [0.0] * 6)),
        ('/effort_controller/commands', 'wrong_length', array([1.0] * 6)),
        ('/effort_controller/commands', 'out_of_range', array([1e9] * 7)),
        ('/effort_controller/commands', 'empty', array([])),
        ('/joint_states', 'empty', state([], [], [], ns)),
        ('/joint_states', 'joint_names', state(NAMES[:6] + ['elbow'], z7, z7, ns)),
        ('/joint_states', 'joint_names', state(NAMES[:6], z7[:6], z7[:6], ns)),
        ('/joint_states', 'wrong_length', state(NAMES, z7[:6], z7, ns)),
        ('/joint_states', 'non_finite', state(NAMES, [nan] * 7, z7, ns)),
        ('/joint_states', 'out_of_range', state(NAMES, z7, [1e6] * 7, ns)),
        ('/exo/model_state', 'empty', array([])),
        ('/exo/model_state', 'wrong_length', array([now] + [0.0] * 27)),
        ('/exo/model_state', 'non_finite', array([now] + [nan] * 28)),
        ('/exo/model_state', 'out_of_range', array([now] + [1e9] * 28)),
        ('/exo/reference', 'empty', array([])),
        ('/exo/reference', 'wrong_length', array([now] + [0.0] * 20)),
        ('/exo/reference', 'non_finite', array([now] + [inf] * 21)),
        ('/exo/reference', 'out_of_range', array([now] + [1e9] * 21)),
    ]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=2.0)
    ap.add_argument('--rate', type=float, default=4000.0, help='messages per second, total')
    ap.add_argument('--wait', type=float, default=1.0, help='s after the first state')
    ap.add_argument('--ack-timeout', type=float, default=60.0,
                    help='s to wait for every reader to acknowledge the last messages')
    ap.add_argument('--out', required=True)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('exo_rmrctc_flood')
    seen = []
    node.create_subscription(JointState, '/joint_states', lambda m: seen.append(1), QOS)
    pubs = {'/effort_controller/commands': Float64MultiArray, '/joint_states': JointState,
            '/exo/model_state': Float64MultiArray, '/exo/reference': Float64MultiArray}
    # keep-all: a reliable keep-last writer drops unacknowledged samples when its history
    # fills (2 of 554 lost under this load); keep-all waits instead, so every one arrives
    from rclpy.qos import HistoryPolicy
    from rclpy.qos import QoSProfile
    keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=QOS.reliability,
                          durability=QOS.durability)
    pubs = {t: node.create_publisher(c, t, keep_all) for t, c in pubs.items()}
    # normal priority, as a misbehaving process without real-time rights would run (with
    # SCHED_FIFO 60 it sent faster but starved the graph into its safe torque)
    while not seen:
        rclpy.spin_once(node, timeout_sec=0.1)
    end = time.monotonic() + args.wait
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    sent = {t: {} for t in pubs}
    start = time.monotonic()
    n = 0
    while time.monotonic() - start < args.seconds:
        for topic, reason, msg in kinds(time.time()):
            pubs[topic].publish(msg)
            sent[topic][reason] = sent[topic].get(reason, 0) + 1
            n += 1
            delay = start + n / args.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    seconds = time.monotonic() - start
    # Reliable delivery of the last samples needs the writers alive until every reader has
    # acknowledged them: a fixed wait lost the flood's tail when a slow host held the graph's
    # process back longer than that.
    from rclpy.duration import Duration
    acked = all(pub.wait_for_all_acked(Duration(seconds=args.ack_timeout))
                for pub in pubs.values())
    with open(args.out, 'w') as f:
        json.dump({'sent': sent, 'seconds': seconds, 'messages': n, 'acked': acked}, f)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()

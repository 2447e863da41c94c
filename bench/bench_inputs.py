"""CPU per received message: rclpy's SingleThreadedExecutor against nodes.InputThread.

A publisher process sends sensor_msgs/JointState (7 joints) at 1 kHz from a deadline loop.
A subscriber process holds a node like ours (parameter services, a 1 Hz timer, one
subscription) and receives for --seconds, once through the executor and once through an
InputThread, alternating --runs times. It reports the CPU time of the subscriber process per
received message (time.process_time, all threads), median of the runs for each.
Usage: python bench/bench_inputs.py [--seconds 5] [--runs 3]
"""
import argparse
import multiprocessing
import os
import statistics
import time


def _env(domain):
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def publisher(domain, stop):
    _env(domain)
    import rclpy
    from sensor_msgs.msg import JointState

    from exo_rmrctc.io.topics import JOINT_STATES
    from exo_rmrctc.ros.qos import qos_profile
    QOS = qos_profile(JOINT_STATES)
    rclpy.init()
    node = rclpy.create_node('bench_inputs_publisher')
    pub = node.create_publisher(JointState, '/bench/joint_states', QOS)
    names = [f'j{i}' for i in range(7)]
    t0, k = time.monotonic(), 0
    while not stop.is_set():
        k += 1
        delay = t0 + k * 1e-3 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        msg = JointState(name=names, position=[0.1] * 7, velocity=[0.2] * 7, effort=[0.3] * 7)
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
    node.destroy_node()
    rclpy.shutdown()


def subscriber(domain, mode, seconds, out):
    _env(domain)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from exo_rmrctc.io.topics import JOINT_STATES
    from exo_rmrctc.ros.input_thread import InputThread
    from exo_rmrctc.ros.qos import qos_profile
    QOS = qos_profile(JOINT_STATES)
    rclpy.init()
    node = rclpy.create_node('bench_inputs_subscriber')
    node.create_timer(1.0, lambda: None)
    count = [0]

    def on_state(msg):
        count[0] += 1
    inputs = None
    if mode == 'executor':
        node.create_subscription(JointState, '/bench/joint_states', on_state, QOS)
    else:
        inputs = InputThread(node)
        inputs.add(JointState, '/bench/joint_states', on_state, QOS)
        inputs.start()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    warm = time.monotonic() + 2.0          # discovery and the first messages
    while time.monotonic() < warm:
        executor.spin_once(timeout_sec=0.05)
    n0, c0, end = count[0], time.process_time(), time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    out.put((mode, (time.process_time() - c0), count[0] - n0))
    if inputs is not None:
        inputs.close()
    node.destroy_node()
    rclpy.shutdown()


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--runs', type=int, default=3)
    args = parser.parse_args()
    ctx = multiprocessing.get_context('spawn')
    domain = 1 + os.getpid() % 100
    stop, out = ctx.Event(), ctx.Queue()
    pub = ctx.Process(target=publisher, args=(domain, stop))
    pub.start()
    per_message = {'executor': [], 'input_thread': []}
    try:
        for _ in range(args.runs):
            for mode in per_message:
                sub = ctx.Process(target=subscriber, args=(domain, mode, args.seconds, out))
                sub.start()
                name, cpu, received = out.get(timeout=120)
                sub.join(30)
                per_message[name].append(cpu / max(received, 1))
                print(f'  {name:12s}: {received} messages in {args.seconds:g} s, '
                      f'{1e3 * cpu / args.seconds:.0f} ms CPU per s, '
                      f'{1e6 * cpu / max(received, 1):.0f} us per message')
    finally:
        stop.set()
        pub.join(10)
    ex, it = (statistics.median(per_message[m]) for m in ('executor', 'input_thread'))
    print(f'median CPU per message: executor {1e6 * ex:.0f} us, InputThread {1e6 * it:.0f} us '
          f'({ex / it:.1f}x)')


if __name__ == '__main__':
    main()

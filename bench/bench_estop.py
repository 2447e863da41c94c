"""E-stop latency per publisher QoS: from a publish on /exo/estop to the plant simulator
engaging it (its e-stop callback's log line, stamped by rcutils at the call).

A plant_simulator process runs in real time (default parameters, its own domain); this
process publishes `data: true` from publishers of each reliability x durability, --runs
times each, resetting the e-stop between (false, then ~/reset_estop). The loop applies an
engaged e-stop at its next cycle, so the time until the safe torque is this figure plus at
most one base period (1 ms). Prints the median and the maximum per QoS, ms.
Usage: python bench/bench_estop.py [--runs 10]
"""
import argparse
import os
import pathlib
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time

CASES = (('RELIABLE', 'VOLATILE'), ('BEST_EFFORT', 'VOLATILE'),
         ('RELIABLE', 'TRANSIENT_LOCAL'), ('BEST_EFFORT', 'TRANSIENT_LOCAL'))
ENGAGED = re.compile(r'\[(\d+\.\d+)\] \[plant_simulator\]: E-STOP engaged')


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--runs', type=int, default=10)
    ap.add_argument('--domain', type=int, default=91)
    args = ap.parse_args()
    os.environ.update(ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                      RCUTILS_LOGGING_BUFFERED_STREAM='0')
    import rclpy
    from rclpy.qos import DurabilityPolicy
    from rclpy.qos import QoSProfile
    from rclpy.qos import ReliabilityPolicy
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    from exo_rmrctc.core.params import load_config
    out = pathlib.Path(tempfile.mkdtemp(prefix='bench_estop_'))
    params = out / 'params.yaml'
    params.write_text(load_config().to_yaml())
    log = open(out / 'plant.log', 'w')
    plant = subprocess.Popen([sys.executable, '-m', 'exo_rmrctc.nodes.plant_simulator',
                              '--ros-args', '--params-file', str(params)], stdout=log,
                             stderr=subprocess.STDOUT, start_new_session=True)
    rclpy.init()
    node = rclpy.create_node('bench_estop')
    reset = node.create_client(Trigger, '/plant_simulator/reset_estop')
    try:
        assert reset.wait_for_service(timeout_sec=60.0), 'plant_simulator did not start'
        figures = {}
        for reliability, durability in CASES:
            pub = node.create_publisher(Bool, '/exo/estop', QoSProfile(
                depth=1, reliability=getattr(ReliabilityPolicy, reliability),
                durability=getattr(DurabilityPolicy, durability)))
            end = time.monotonic() + 20.0
            while pub.get_subscription_count() < 1 and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            _spin(node, 0.5)                      # the reader matches a little after
            latencies = []
            for _ in range(args.runs):
                seen = len(ENGAGED.findall((out / 'plant.log').read_text()))
                sent = time.time()
                pub.publish(Bool(data=True))
                end = time.monotonic() + 5.0
                stamps = []
                while time.monotonic() < end:
                    stamps = ENGAGED.findall((out / 'plant.log').read_text())
                    if len(stamps) > seen:
                        break
                    time.sleep(0.002)
                if len(stamps) > seen:
                    latencies.append((float(stamps[seen]) - sent) * 1e3)
                pub.publish(Bool(data=False))
                _spin(node, 0.1)
                future = reset.call_async(Trigger.Request())
                rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
                _spin(node, 0.1)
            node.destroy_publisher(pub)
            figures[(reliability, durability)] = latencies
        print(f'e-stop publish -> plant engaged, {args.runs} presses per QoS (ms):')
        for (reliability, durability), values in figures.items():
            missed = args.runs - len(values)
            text = (f'median {statistics.median(values):.2f}, max {max(values):.2f}'
                    if values else 'never engaged')
            print(f'  {reliability.lower():11s} {durability.lower():15s} {text}'
                  + (f' ({missed} not engaged)' if missed else ''))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        os.killpg(plant.pid, signal.SIGINT)
        try:
            plant.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(plant.pid, signal.SIGKILL)
        log.close()


def _spin(node, seconds):
    import rclpy
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


if __name__ == '__main__':
    main()

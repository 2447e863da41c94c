"""Helpers of the process-level tests: node commands, a bag's progress, fresh_domain, and the
fixture test_node (an rclpy node of the test's own; the fixtures ros_env and processes are
test/conftest.py's)."""
import pathlib
import sys
import time

from domains import fresh_domain
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
__all__ = ['ROOT', 'fresh_domain', 'node_command', 'wait_recorded', 'as_read']


def node_command(name, *ros_args):
    return [sys.executable, '-m', f'exo_rmrctc.nodes.{name}', '--ros-args', *ros_args]


def wait_recorded(bag, count=500, timeout=120.0):
    """/joint_states in the bag a recorder is still writing, once it holds more than `count`
    in complete chunks (or `timeout` s passed): tests that stop a recorder wait for what it
    recorded, not for a fixed time, which a slow host's start-up alone outlasted."""
    from exo_rmrctc.io.mcap_ros2 import read_messages
    seen, deadline = 0, time.monotonic() + timeout
    while seen <= count and time.monotonic() < deadline:
        time.sleep(0.5)
        try:
            seen = sum(1 for _ in read_messages(bag, ['/joint_states']))
        except Exception:         # noqa: BLE001 - not yet a file, or not yet its header
            seen = 0
    return seen


def as_read(result, config):
    """{'q', 'qd'}: an offline run's true states as the configuration's encoder reads them
    (empty for exact sensors)."""
    from exo_rmrctc.core.run_setup import encoder
    sensor = encoder(config)
    sensor.reset(result.q[0], result.qd[0])
    if sensor.exact:
        return {}
    read = [sensor.measure(q, qd) for q, qd in zip(result.q, result.qd)]
    return {'q': np.array([r[0] for r in read]), 'qd': np.array([r[1] for r in read])}


@pytest.fixture
def test_node(ros_env):
    import rclpy
    rclpy.init()
    node = rclpy.create_node('exo_rmrctc_test')
    yield node
    node.destroy_node()
    rclpy.try_shutdown()

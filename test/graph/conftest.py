"""Process-level fixtures: an isolated ROS domain per test and node processes that are always
cleaned up, whatever the test does."""
import itertools
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
_DOMAINS = itertools.count()


def fresh_domain():
    """A ROS_DOMAIN_ID for one test: spread by process id so that parallel runs differ."""
    return 1 + (os.getpid() * 7 + next(_DOMAINS)) % 100


@pytest.fixture
def ros_env(monkeypatch):
    domain = fresh_domain()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return dict(os.environ)


@pytest.fixture
def processes():
    """Start node processes with spawn(...); every one is killed at teardown."""
    started = []

    def spawn(args, env, log):
        out = open(log, 'w')
        p = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, env=env,
                             start_new_session=True)
        started.append((p, out))
        return p
    yield spawn
    for p, _out in started:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
    deadline = time.monotonic() + 5
    for p, out in started:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)
        out.close()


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

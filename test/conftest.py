"""Shared fixtures (fixed seeds, the two standard subjects, an isolated ROS domain, node
processes that are always cleaned up, whatever the test does) and the suite's hooks: its
split over workers, and why a rerun test failed first."""
import os
import pathlib
import signal
import subprocess
import time

from domains import fresh_domain
import numpy as np
import pytest

from exo_rmrctc.core import LowerLimbModel
from exo_rmrctc.core import Subject


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


@pytest.fixture(scope='session')
def paper_model():
    return LowerLimbModel(Subject.paper())


@pytest.fixture(scope='session')
def tall_model():
    return LowerLimbModel(Subject.from_weight_height(weight_lb=200, height_in=75))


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


# the tests that start node processes or ROS participants
_PROCESS_DIRS = tuple(pathlib.Path(__file__).parent / d for d in ('processes', 'ros'))


def pytest_collection_modifyitems(config, items):
    """With pytest-xdist (`make test` runs two workers, --dist loadgroup), the tests that
    start node processes run one after another on one worker, as they would alone: most of
    their time is waiting on processes, and two graphs at once would share the host's cores
    between two sets of real-time loops. The CPU-bound tests run on the other worker
    meanwhile, as any other load on the host would."""
    if not config.pluginmanager.hasplugin('xdist'):      # `-p no:xdist`: one process anyway
        return
    for item in items:
        if any(d in pathlib.Path(str(item.path)).parents for d in _PROCESS_DIRS):
            item.add_marker(pytest.mark.xdist_group('node_processes'))


_RERUNS = []


def pytest_runtest_logreport(report):
    """Keep why a test was rerun (pytest-rerunfailures marks the failed try 'rerun'), so
    that a green run with reruns says what failed first, not only which test."""
    if report.outcome == 'rerun' and report.longrepr is not None:
        lines = [line for line in report.longreprtext.splitlines() if line.startswith('E ')]
        _RERUNS.append((report.nodeid, lines[:6] or report.longreprtext.splitlines()[-3:]))


def pytest_terminal_summary(terminalreporter):
    if _RERUNS:
        terminalreporter.section('why tests were rerun')
        for nodeid, lines in _RERUNS:
            terminalreporter.write_line(nodeid)
            for line in lines:
                terminalreporter.write_line(f'    {line}')

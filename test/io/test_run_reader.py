"""The bag read window by window is the bag read whole: RunWindows against read_run."""
import numpy as np
import pytest

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.result import FIELDS
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io import cdr
from exo_rmrctc.io.mcap_ros2 import BagWriter
from exo_rmrctc.io.run_bag import write_run
from exo_rmrctc.io.run_reader import read_run
from exo_rmrctc.io.run_reader import RunWindows
from exo_rmrctc.io.topics import COMMANDS
from exo_rmrctc.io.topics import JOINT_STATES


@pytest.fixture(scope='module')
def run():
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    return simulate(setup, 'rmrctc', duration=0.6)


def _concatenated(path, window_rows, lag_ns):
    windows = RunWindows(path, window_rows=window_rows, lag_ns=lag_ns)
    parts = list(windows)
    assert all(len(p.t) <= window_rows for p in parts)
    return parts, windows


def _same_rows(parts, whole):
    for name in ('t',) + FIELDS:
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]),
                                      getattr(whole, name), err_msg=name)


@pytest.mark.parametrize('window_rows, lag_ns', [(1, 2_000_000_000), (64, 50_000_000),
                                                 (137, 2_000_000_000)])
def test_an_offline_bag_read_in_windows_is_the_bag_read_whole(tmp_path, run, window_rows,
                                                              lag_ns):
    path = tmp_path / 'run.mcap'
    write_run(run, path)
    whole = read_run(path)
    assert np.isfinite(whole.tau_cmd).all() and np.isfinite(whole.q_model).all()
    parts, windows = _concatenated(path, window_rows, lag_ns)
    assert len(parts) == -(-len(whole.t) // window_rows)
    _same_rows(parts, whole)
    assert windows.meta == whole.meta and windows.rows == len(whole.t)


def _wall_bag(path, run, seed):
    """A real-time bag of run's states, each answered by 0, 1 or 2 commands 0.2-1.5 ms after
    it (one logged after the next state answers that one's period, or none)."""
    rng = np.random.default_rng(seed)
    t0 = 1_800_000_000_000_000_000
    with BagWriter(path) as bag:
        bag.add_topic(JOINT_STATES, 'sensor_msgs/msg/JointState')
        bag.add_topic(COMMANDS, 'std_msgs/msg/Float64MultiArray')
        bag.add_metadata('exo_rmrctc_recording', {'clock': 'wall'})
        for k in range(len(run.t)):
            stamp = t0 + k * 1_000_000
            bag.write(JOINT_STATES, cdr.encode_joint_state(
                stamp, run.joint_names, run.q[k], run.qd[k], run.tau_applied[k - 1]),
                stamp + 50_000, stamp)
            for _ in range(rng.choice([0, 1, 1, 1, 2])):
                at = stamp + int(rng.uniform(0.2e6, 1.5e6))
                bag.write(COMMANDS, cdr.encode_float64_multi_array(
                    list(run.tau_cmd[k] + rng.normal(size=7))), at, at)


@pytest.mark.parametrize('seed', [1, 2])
def test_a_real_time_bag_read_in_windows_is_the_bag_read_whole(tmp_path, run, seed):
    path = tmp_path / 'wall.mcap'
    _wall_bag(path, run, seed)
    whole = read_run(path)
    assert np.isfinite(whole.tau_cmd).any(axis=1).mean() > 0.5        # matched by log time
    assert np.isnan(whole.tau_cmd).any(axis=1).any()                   # and some rows none
    for window_rows, lag_ns in ((1, 2_000_000), (50, 3_000_000), (333, 2_000_000_000)):
        parts, _windows = _concatenated(path, window_rows, lag_ns)
        _same_rows(parts, whole)


def test_windows_need_a_positive_size(tmp_path, run):
    path = tmp_path / 'run.mcap'
    write_run(run, path)
    with pytest.raises(ValueError, match=r'window_rows must be >= 1 \(window_rows: 0\)'):
        RunWindows(path, window_rows=0)

"""A disk that fails under a run: the bag's folder full, or read-only. The recorder stops
writing with an ERROR naming the file, the leg's control goes on as if nothing happened (the
graph does not depend on the recorder), the bag reads back up to its last complete chunk, and
the run exits 1 with one line. The folders are small tmpfs mounts the test makes (skipped,
saying why, where this machine does not let it mount)."""
import contextlib
import subprocess
import sys

import numpy as np
import pytest

from exo_rmrctc.io.bag_reader import scan
from exo_rmrctc.io.run_reader import read_run

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]

# bytes: a disk that fills a few seconds into a lockstep run of the sequential scenario (whose
# bag is about 10 MB)
SMALL_DISK = 2 * 2 ** 20


@contextlib.contextmanager
def _tmpfs(path, size, read_only=False):
    path.mkdir()
    options = f'size={size}' + (',ro' if read_only else '')
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(path)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f'this machine does not let the test mount a tmpfs: '
                    f'{mounted.stderr.strip() or mounted.returncode}')
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)], capture_output=True)


def _run(bag, out, ros_env):
    return subprocess.run(
        [sys.executable, '-m', 'exo_rmrctc.cli', 'run', '--sim-time', '--scenario',
         'sequential', '--bag', str(bag), '--out', str(out), '--no-figures', '--domain-id',
         ros_env['ROS_DOMAIN_ID']], env=ros_env, capture_output=True, text=True, timeout=300)


def test_a_full_disk_stops_the_recording_not_the_leg_and_fails_the_run(tmp_path, ros_env):
    roomy = _run(tmp_path / 'roomy.mcap', tmp_path / 'roomy', ros_env)
    assert roomy.returncode == 0, roomy.stderr
    with _tmpfs(tmp_path / 'disk', SMALL_DISK) as disk:
        bag = disk / 'run.mcap'
        full = _run(bag, tmp_path / 'full', ros_env)
        damage = scan(bag)
        torn = read_run(bag)
    errors = [line for line in full.stderr.splitlines() if line.startswith('error:')]
    assert full.returncode == 1 and len(errors) == 1, full.stderr
    assert f'{bag}: torn' in errors[0], errors
    logs = ''.join(p.read_text() for p in (tmp_path / 'full' / 'logs').iterdir())
    assert f'writing stopped: {bag}: No space left on device' in logs
    # what the bag holds reads back, up to its last complete chunk
    assert not damage.finished and not damage.corrupted and damage.messages > 1000
    # and the leg did what it does on a roomy disk: the lockstep run is deterministic
    # (rows whose command or sample the torn end cut off are NaN: those are left out)
    whole = read_run(tmp_path / 'roomy.mcap')
    n = len(torn.t)
    rows = np.isfinite(torn.q).all(axis=1) & np.isfinite(torn.tau_cmd).all(axis=1)
    assert 1000 < n < len(whole.t) and rows.sum() > n - 10, (n, rows.sum())
    np.testing.assert_array_equal(torn.q[rows], whole.q[:n][rows])
    np.testing.assert_array_equal(torn.tau_cmd[rows], whole.tau_cmd[:n][rows])


def test_a_read_only_folder_is_refused_before_the_run(tmp_path, ros_env):
    with _tmpfs(tmp_path / 'ro', 2 ** 20, read_only=True) as folder:
        run = _run(folder / 'run.mcap', tmp_path / 'out', ros_env)
    assert run.returncode == 2, run.stderr
    assert run.stderr.splitlines() == [
        f'error: --bag must be in a folder this user can write (--bag: {folder}/run.mcap)']

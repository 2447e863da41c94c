"""The CPU quota read from the process's cgroup, and the pinning that keeps a container from
spending it early. Fake cgroup trees stand for the hosts' (v1, v2, a container's view)."""
import os
import subprocess
import sys

import pytest

from exo_rmrctc.ros.cpu_quota import cpu_quota


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_v1_quota_is_the_tightest_of_the_cgroup_and_those_above(tmp_path):
    proc = tmp_path / 'cgroup'
    _write(proc, '3:cpuset:/\n2:cpu,cpuacct:/grp/sub\n0::/\n')
    root = tmp_path / 'fs'
    _write(root / 'cpu,cpuacct/grp/sub/cpu.cfs_quota_us', '-1\n')        # none of its own
    _write(root / 'cpu,cpuacct/grp/sub/cpu.cfs_period_us', '100000\n')
    _write(root / 'cpu,cpuacct/grp/cpu.cfs_quota_us', '50000\n')
    _write(root / 'cpu,cpuacct/grp/cpu.cfs_period_us', '100000\n')
    assert cpu_quota(proc, root) == 0.5
    _write(root / 'cpu,cpuacct/grp/cpu.cfs_quota_us', '-1\n')
    assert cpu_quota(proc, root) is None


def test_v2_quota_from_cpu_max(tmp_path):
    proc = tmp_path / 'cgroup'
    _write(proc, '0::/a/b\n')
    root = tmp_path / 'fs'
    _write(root / 'cgroup.controllers', 'cpu memory\n')
    _write(root / 'a/b/cpu.max', '150000 100000\n')
    _write(root / 'a/cpu.max', 'max 100000\n')
    assert cpu_quota(proc, root) == 1.5
    _write(root / 'a/b/cpu.max', 'max 100000\n')
    assert cpu_quota(proc, root) is None


def test_a_containers_view_reads_its_mount_root(tmp_path):
    """Without a cgroup namespace a container sees the host's path for its cgroup, which its
    own mount shows as the root."""
    proc = tmp_path / 'cgroup'
    _write(proc, '1:cpu:/docker/0123abcd\n')
    root = tmp_path / 'fs'
    _write(root / 'cpu/cpu.cfs_quota_us', '100000\n')
    _write(root / 'cpu/cpu.cfs_period_us', '100000\n')
    assert cpu_quota(proc, root) == 1.0


def test_nothing_to_read_is_no_limit(tmp_path):
    assert cpu_quota(tmp_path / 'missing', tmp_path) is None
    proc = tmp_path / 'cgroup'
    _write(proc, '4:memory:/x\n1:cpu:/\n')
    assert cpu_quota(proc, tmp_path / 'fs') is None


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='needs two CPUs to pin to one')
def test_fit_to_quota_pins_the_process_to_whole_cpus_of_its_quota():
    code = ('import os; from exo_rmrctc.ros.cpu_quota import fit_to_quota; '
            'before = sorted(os.sched_getaffinity(0)); '
            'print(fit_to_quota(99.0)); print(fit_to_quota(1.7)); '
            'print(sorted(os.sched_getaffinity(0)) == before[:1])')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out[0] == 'None'                          # a quota above its CPUs: left alone
    assert 'running on CPU' in out[1] and out[2] == 'True'


def test_unreadable_limits_are_no_limit(tmp_path):
    proc = tmp_path / 'cgroup'
    _write(proc, '0::/a\n')
    root = tmp_path / 'fs'
    _write(root / 'cgroup.controllers', 'cpu\n')
    for text in ('', 'garbage\n', '100000\n', '-5 100000\n', '100000 0\n'):
        _write(root / 'a/cpu.max', text)
        assert cpu_quota(proc, root) is None, text

"""Run a node process within its CPU quota: a container limited to N CPUs (`docker run
--cpus=N`, a Kubernetes CPU limit) but free to use more cores than that.

The kernel enforces such a quota per period (CFS bandwidth, 100 ms by default): a group
whose threads run on two cores at once spends a one-CPU quota in half the period, and then
every thread of the group, the 1 kHz plant loop with them, waits for the next period.
Pinned to floor(N) cores, the group can never use more than its quota, so it is never held
off, and the loops keep their period as long as the work fits (docs/graph.md).

cpu_quota() reads the limit from the process's cgroup (v2 cpu.max, v1 cpu.cfs_quota_us and
cpu.cfs_period_us), the tightest of its cgroup and the ones above it. fit_to_quota() pins the
calling process, and so every thread it starts later, to the first floor(N) of its allowed
CPUs: every process of the graph in the same container chooses the same ones.
"""
import math
import os
import pathlib

__all__ = ['cpu_quota', 'fit_to_quota']


def _read(path):
    try:
        return path.read_text().split()
    except OSError:
        return None


def _read_lines(path):
    try:
        text = pathlib.Path(path).read_text()
    except OSError:
        return []
    return [line for line in text.splitlines() if line.count(':') >= 2]


def _ratio(quota, period):
    """quota / period from the files' first fields; None for no limit or unreadable text
    (a node must start whatever a host's cgroup files hold)."""
    try:
        quota, period = int(quota[0]), int(period[0])
    except (TypeError, IndexError, ValueError):
        return None
    return quota / period if quota > 0 and period > 0 else None


def _v2_limit(directory):
    fields = _read(directory / 'cpu.max')                 # 'max 100000' or '50000 100000'
    return _ratio(fields, fields[1:]) if fields else None


def _v1_limit(directory):
    return _ratio(_read(directory / 'cpu.cfs_quota_us'), _read(directory / 'cpu.cfs_period_us'))


def cpu_quota(proc_cgroup='/proc/self/cgroup', root='/sys/fs/cgroup'):
    """CPUs per second this process's cgroup may use (quota / period), or None (no limit,
    or no cgroup to read)."""
    lines = _read_lines(proc_cgroup)
    root = pathlib.Path(root)
    limits = []
    for line in lines:
        _hierarchy, controllers, path = line.split(':', 2)
        if controllers == '':                         # v2: the unified hierarchy
            mount, limit = root if (root / 'cgroup.controllers').exists() \
                else root / 'unified', _v2_limit
        elif 'cpu' in controllers.split(','):
            mount, limit = root / controllers, _v1_limit
            if not mount.exists():
                mount = root / 'cpu'
        else:
            continue
        # the cgroup and those above it; inside a container the path may name the host's
        # view of it, which the container's mount shows as its root
        directory = mount / path.strip().lstrip('/')
        if not directory.exists():
            directory = mount
        while True:
            value = limit(directory)
            if value is not None:
                limits.append(value)
            if directory == mount:
                break
            directory = directory.parent
    return min(limits) if limits else None


def fit_to_quota(quota=None):
    """Pin this process to as many of its CPUs as its quota allows, when that is fewer than
    it may run on now. Call before any thread starts (rclpy.init starts the middleware's).
    Returns what was done, as text for the log, or None (nothing to do)."""
    quota = cpu_quota() if quota is None else quota
    try:
        allowed = sorted(os.sched_getaffinity(0))
    except AttributeError:                            # not Linux
        return None
    if quota is None or quota >= len(allowed):
        return None
    keep = allowed[:max(1, math.floor(quota + 1e-9))]
    try:
        os.sched_setaffinity(0, keep)
    except OSError as exc:
        return f'CPU quota {quota:g} of {len(allowed)} CPUs; pinning refused ({exc})'
    return (f'CPU quota {quota:g} of {len(allowed)} CPUs: running on CPU '
            f'{", ".join(map(str, keep))}, so that the quota is never spent early')

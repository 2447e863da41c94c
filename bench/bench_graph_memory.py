"""The graph's resident memory through a long real-time run: `exo-rmrctc run` (one container
of the nodes and the recorder, as a user starts it, or --separate) for --duration s, every
process of it sampled every --every s from /proc (VmRSS). Prints each sample's RSS per process
and in all, then the growth from --after s on (the warm-up: compiled kernels, the
middleware's pools, the bag's first chunks) to the end, in all and per process, and per
minute.
Usage: python bench/bench_graph_memory.py [--duration 1800] [--every 30] [--after 120]
       [--domain-id 93] [--separate]
"""
import argparse
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time


def _children(pid):
    """The pids of pid's descendants, from /proc."""
    parents = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                fields = pathlib.Path(f'/proc/{entry}/stat').read_text().rsplit(')', 1)[1]
            except OSError:
                continue
            parents.setdefault(int(fields.split()[1]), []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _rss(pid):
    """(name, VmRSS MiB) of a process, or None when it is gone."""
    try:
        status = pathlib.Path(f'/proc/{pid}/status').read_text()
        argv = pathlib.Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return None
    kib = next((int(line.split()[1]) for line in status.splitlines()
                if line.startswith('VmRSS:')), 0)
    words = [a.decode() for a in argv if a and not a.startswith(b'-')]
    name = next((w.rsplit('.', 1)[-1] for w in words if w.startswith('exo_rmrctc.')),
                pathlib.Path(words[0]).name if words else str(pid))
    if name == 'cli':
        name = 'launcher'
    return name, kib / 1024.0


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--duration', type=float, default=1800.0, help='s of the run')
    parser.add_argument('--every', type=float, default=30.0, help='s between samples')
    parser.add_argument('--after', type=float, default=120.0,
                        help='s of warm-up before the growth is counted')
    parser.add_argument('--domain-id', default='93')
    parser.add_argument('--separate', action='store_true',
                        help='each node in a process of its own (run --separate)')
    args = parser.parse_args()
    env = dict(os.environ, ROS_DOMAIN_ID=args.domain_id, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    samples = []                          # (s, {name: MiB})
    with tempfile.TemporaryDirectory() as tmp:
        launcher = subprocess.Popen(
            [sys.executable, '-m', 'exo_rmrctc.cli', 'run', '--duration', f'{args.duration:g}',
             '--bag', str(pathlib.Path(tmp) / 'run.mcap'), '--no-figures']
            + (['--separate'] if args.separate else []),
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
        start = time.monotonic()
        try:
            while launcher.poll() is None:
                time.sleep(args.every - (time.monotonic() - start) % args.every)
                at = time.monotonic() - start
                found = {}
                for pid in [launcher.pid] + _children(launcher.pid):
                    got = _rss(pid)
                    if got is not None:
                        found[got[0]] = found.get(got[0], 0.0) + got[1]
                if launcher.poll() is None and at < args.duration:
                    samples.append((at, found))
                    print(f'{at:7.0f} s: {sum(found.values()):7.1f} MiB  ' + ', '.join(
                        f'{k} {v:.1f}' for k, v in sorted(found.items())), flush=True)
        finally:
            if launcher.poll() is None:
                os.killpg(launcher.pid, signal.SIGINT)
            launcher.wait(120)
    if launcher.returncode != 0:
        raise SystemExit(f'the run failed: {launcher.stderr.read().decode()[-2000:]}')
    warm = [s for s in samples if s[0] >= args.after]
    if len(warm) < 2:
        raise SystemExit(f'too few samples after {args.after:g} s: {len(warm)}')
    (t0, first), (t1, last) = warm[0], warm[-1]
    minutes = (t1 - t0) / 60.0
    total = sum(last.values()) - sum(first.values())
    print(f'growth from {t0:.0f} s to {t1:.0f} s: {total:+.2f} MiB in all '
          f'({total / minutes:+.3f} MiB/min); ' + ', '.join(
              f'{k} {last.get(k, 0.0) - first.get(k, 0.0):+.2f}' for k in sorted(last)))


if __name__ == '__main__':
    main()

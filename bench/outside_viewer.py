"""A Foxglove viewer outside the graph, in a process of its own (test/processes/viewer.py's
client): connects to the live view on --port (retrying while the graph starts), subscribes
to every channel, reads for --seconds after the first /joint_states arrives, then prints
`received N messages on T topics, CPU S s`. --cgroup DIR first moves this process into that
cgroup-v1 CPU group: with the bench in a 1-CPU cgroup the graph has the quota to itself, as
it would with Foxglove on another machine (DIR=/sys/fs/cgroup/cpu, the host's root group). Run by
bench_graph.py --live --viewer-cgroup."""
import argparse
import os
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'test' / 'processes'))
from viewer import Viewer  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--port', type=int, required=True)
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--cgroup', type=pathlib.Path)
    parser.add_argument('--wait', type=float, default=120.0)
    args = parser.parse_args()
    if args.cgroup is not None:
        (args.cgroup / 'tasks').write_text(f'{os.getpid()}\n')
    viewer = Viewer(args.port, timeout=args.wait)
    deadline = time.monotonic() + args.wait
    while '/joint_states' not in viewer.messages and time.monotonic() < deadline:
        time.sleep(0.05)
    c0 = time.process_time()
    time.sleep(args.seconds)
    cpu = time.process_time() - c0
    viewer.close()
    received = sum(len(m) for m in viewer.messages.values())
    print(f'received {received} messages on {len(viewer.messages)} topics, CPU {cpu:.3f} s',
          flush=True)


if __name__ == '__main__':
    main()

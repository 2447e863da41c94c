"""The liveness behind a controller_manager, timed: the graph through the stand-ins of
test/processes/ (stand_in_controller_manager.py: a JointGroupEffortController, which holds the
last command for ever, topic-based hardware and joint_state_broadcaster), as
test/processes/test_ros2_control_graph.py runs it.

Per run it prints, for a kill -9 and a SIGSTOP of the joint controller, the time from the
signal to the first state whose applied torque is the safe torque (the target: within
command_timeout_s plus one base period), and for a SIGSTOP of the leg's process (a driver that
stops measuring), the time to the joint controller's first command that is the safe torque
(the target: state_timeout_s plus one period). The states are timed by their stamps; the
commands carry none and are timed by their receipt in this process, which can only add.

Usage: python bench/bench_liveness.py [--runs N]
"""
import argparse
import os
import pathlib
import signal
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / 'test' / 'processes'), str(ROOT / 'test')]

from graph_session import graph_session  # noqa: E402


def _one(kind, tmp, domain):
    from test_ros2_control_graph import config
    from test_ros2_control_graph import start_graph
    from test_ros2_control_graph import Watch

    from exo_rmrctc.core.safety.supervisor import damping_torque
    with graph_session(domain, 'bench_liveness') as (env, spawn, node):
        graph = start_graph(tmp, env, spawn, node)
        watch = Watch(node)
        watch.spin(3.0)
        c = config()
        # the states by their stamps (wall clock), the commands by their receipt here
        stopped = time.monotonic() if kind == 'driver' else time.time()
        if kind == 'driver':
            os.kill(graph['plant'].pid, signal.SIGSTOP)
            watch.spin(1.0)
            os.kill(graph['plant'].pid, signal.SIGCONT)
            p = c['joint_controller']
            held = watch.rows[-1][1]
            safe = damping_torque(held, p['safe_damping'], p['effort_limit'])
            first = next((when for when, tau in watch.commands
                          if when > stopped and np.allclose(tau, safe, atol=1e-9)), None)
        else:
            os.kill(graph['controller'].pid, signal.SIGKILL if kind == 'kill -9'
                    else signal.SIGSTOP)
            watch.spin(1.0)
            t, safe = watch.safe_rows(c['plant_simulator'], stopped)
            first = t[np.flatnonzero(safe)[0]] if safe.any() else None
            if kind == 'SIGSTOP':
                os.kill(graph['controller'].pid, signal.SIGCONT)
        return None if first is None else first - stopped


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=5, help='runs of each fault (default 5)')
    args = parser.parse_args()
    from test_ros2_control_graph import config
    c = config()
    period = c['/**']['base_period_s']
    targets = {'kill -9': c['plant_simulator']['command_timeout_s'] + period,
               'SIGSTOP': c['plant_simulator']['command_timeout_s'] + period,
               # the driver's count comes once per model period (10 ms), so it is judged
               # against state_timeout_s: at max_state_age_s one late count would trip it
               'driver': c['joint_controller']['state_timeout_s'] + period}
    domain = 100 + os.getpid() % 100
    for kind, target in targets.items():
        figures = []
        for run in range(args.runs):
            with tempfile.TemporaryDirectory() as tmp:
                # each run its own domain: a graph that went down leaves nothing behind
                figures.append(_one(kind, pathlib.Path(tmp), domain + run))
        shown = ', '.join('never' if f is None else f'{1e3 * f:.0f}' for f in figures)
        within = sum(f is not None and f <= target for f in figures)
        label = 'frozen driver' if kind == 'driver' else f'{kind} of the joint controller'
        print(f'{label}: safe torque after [{shown}] ms; within {1e3 * target:.0f} ms in '
              f'{within} of {len(figures)}')


if __name__ == '__main__':
    main()

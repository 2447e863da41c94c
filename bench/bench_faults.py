"""The fault-injection figures (docs/safety.md), over several runs: garbage on every input
at kHz rates, and kill -9 of the joint controller with a restart. Runs the suite's own
scenarios (test/processes/test_faults.py) --runs times each, without reruns, and prints what
they measure (messages per second through, safe-torque delay, restart delay, torque steps)
and how many runs passed every check; the exit code is the number of failed runs.
Usage: python bench/bench_faults.py [--runs 3] [--only garbage|kill]
"""
import argparse
import os
import pathlib
import sys
import tempfile
import traceback

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test/processes'))

from test_faults import test_garbage_on_every_input_is_counted_and_changes_nothing  # noqa: E402,E501
from test_faults import test_kill_9_of_the_joint_controller_then_a_restart  # noqa: E402

SCENARIOS = {'garbage': test_garbage_on_every_input_is_counted_and_changes_nothing,
             'kill': test_kill_9_of_the_joint_controller_then_a_restart}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--runs', type=int, default=3)
    ap.add_argument('--only', choices=tuple(SCENARIOS))
    args = ap.parse_args()
    failed = {name: 0 for name in SCENARIOS}
    for k in range(args.runs):
        for name, scenario in SCENARIOS.items():
            if args.only and name != args.only:
                continue
            env = dict(os.environ, ROS_DOMAIN_ID=str(150 + (os.getpid() + k) % 50),
                       ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
            os.environ.update(env)
            with tempfile.TemporaryDirectory() as tmp:
                try:
                    scenario(pathlib.Path(tmp), env)
                    print(f'{name} run {k + 1}: every check passed', flush=True)
                except AssertionError:
                    failed[name] += 1
                    print(f'{name} run {k + 1}: FAILED '
                          + ' | '.join(traceback.format_exc().strip().splitlines()[-3:]),
                          flush=True)
    for name, n in failed.items():
        if not args.only or name == args.only:
            print(f'{name}: {args.runs - n} of {args.runs} runs passed every check')
    return sum(failed.values())


if __name__ == '__main__':
    raise SystemExit(main())

"""Run one benchmark of two source trees of this package in turns, so that both meet the same
hours of this host (its speed varies between hours and days, docs/graph.md).

Each turn runs `python bench/<bench> <args>` of one tree with that tree on PYTHONPATH (the
node processes the bench starts inherit it), in this environment's interpreter, and prints
its output under a heading. Compare the figures of the two trees turn by turn: a ratio
measured within a pair of turns holds across hours, an absolute figure does not.
--after-args gives the after tree's bench arguments of its own (options the before tree's
bench does not know), appended to ARGS.
Usage: python bench/side_by_side.py BEFORE_TREE AFTER_TREE [--turns 3] [--after-args "..."]
       BENCH [ARGS...]
e.g.   python bench/side_by_side.py ../before . bench_graph.py --runs 1 --duration 30
"""
import argparse
import os
import pathlib
import shlex
import subprocess
import sys


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('before', type=pathlib.Path)
    parser.add_argument('after', type=pathlib.Path)
    parser.add_argument('--turns', type=int, default=3)
    parser.add_argument('--after-args', default='', help="the after tree's own arguments")
    parser.add_argument('bench')
    parser.add_argument('args', nargs=argparse.REMAINDER)
    args = parser.parse_args()
    trees = {'before': args.before.resolve(), 'after': args.after.resolve()}
    for tree in trees.values():
        if not (tree / 'bench' / args.bench).is_file():
            raise SystemExit(f'error: {tree} has no bench/{args.bench} (tree: {tree})')
    for turn in range(args.turns):
        for name, tree in trees.items():
            print(f'=== turn {turn + 1}, {name} ({tree})', flush=True)
            env = dict(os.environ, PYTHONPATH=str(tree))
            own = shlex.split(args.after_args) if name == 'after' else []
            done = subprocess.run([sys.executable, str(tree / 'bench' / args.bench),
                                   *args.args, *own], cwd=tree, env=env)
            if done.returncode:
                raise SystemExit(f'error: {name} exited {done.returncode}')


if __name__ == '__main__':
    main()

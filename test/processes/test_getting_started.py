"""docs/getting-started.md works as written: every `sh` block, in order, in a folder of its own
beside the clone's config/, as a user's shell would run it after `. .venv/bin/activate`.

A block runs in bash with `set -e`, so that any command of it that fails fails the test; its
`&` lines are the nodes a user starts in shells of their own, stopped by the block itself
(as the user's Ctrl-C) or, if it fails, with its process group. An `sh interactive` block is
a server that runs until Ctrl-C: it must come up, then stop cleanly on SIGINT.
"""
import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import pytest

pytestmark = [pytest.mark.process, pytest.mark.slow, pytest.mark.flaky(reruns=1, reruns_delay=2)]

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOC = ROOT / 'docs' / 'getting-started.md'
_BLOCK = re.compile(r'^```sh( interactive)?\n(.*?)^```$', re.MULTILINE | re.DOTALL)
_GOAL = re.compile(r'^## (\d+\. .+)$', re.MULTILINE)
# s: a block's longest run (the slowest, the gain check, takes a minute or two)
BLOCK_TIMEOUT_S = 600
# s a server is given to come up (a bag read and its channels advertised) and to stop
SERVE_TIMEOUT_S = 120
STOP_TIMEOUT_S = 30


def blocks():
    """[(goal, interactive, script)] of the document, in order."""
    text = DOC.read_text()
    goals = [(m.start(), m.group(1)) for m in _GOAL.finditer(text)]
    out = []
    for m in _BLOCK.finditer(text):
        goal = next((g for at, g in reversed(goals) if at < m.start()), 'before the goals')
        out.append((goal, bool(m.group(1)), m.group(2)))
    return out


def _shell(script, env, cwd, log):
    return subprocess.Popen(['bash', '-c', f'set -e\n{script}'], cwd=cwd, env=env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(process):
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(10)


def _run(script, env, cwd, log_path):
    with open(log_path, 'w') as log:
        process = _shell(script, env, cwd, log)
        try:
            code = process.wait(BLOCK_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            code = 'timeout'
        finally:
            _stop(process)
    return code


def _serve(script, env, cwd, log_path):
    """The server's exit code after SIGINT, once it said it serves (None: it never did)."""
    with open(log_path, 'w') as log:
        process = _shell(script, env, cwd, log)
        try:
            deadline = time.monotonic() + SERVE_TIMEOUT_S
            while time.monotonic() < deadline and process.poll() is None:
                if 'serving ' in log_path.read_text():
                    os.killpg(process.pid, signal.SIGINT)
                    return process.wait(STOP_TIMEOUT_S)
                time.sleep(0.5)
            return None
        finally:
            _stop(process)


def test_the_document_has_the_six_goals_each_with_commands():
    goals = {goal for goal, _interactive, _script in blocks()}
    assert len(goals) == 6 and len(_GOAL.findall(DOC.read_text())) == 6, goals


def test_every_command_of_getting_started_runs_as_written(ros_env, tmp_path):
    env = dict(ros_env, PATH=f'{pathlib.Path(sys.executable).parent}:{ros_env["PATH"]}')
    (tmp_path / 'config').symlink_to(ROOT / 'config')
    (tmp_path / 'out').mkdir()                      # as `make demo` leaves it
    for number, (goal, interactive, script) in enumerate(blocks()):
        log = tmp_path / f'block{number}.log'
        code = (_serve if interactive else _run)(script, env, tmp_path, log)
        assert code == 0, f'{goal}, block {number}: exit {code}\n{script}\n{log.read_text()}'
    # what the goals promise is there
    for made in ('paper/run.mcap', 'table7/table7.md', 'lockstep.mcap', 'realtime/summary.json',
                 'lockstep.png', 'eq54_on_this_host/summary.json', 'mine/summary.json',
                 'leg.urdf', 'remote/summary.json', 'by_hand/summary.json'):
        assert (tmp_path / 'out' / made).is_file(), made

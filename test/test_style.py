import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_ruff_clean():
    done = subprocess.run([sys.executable, '-m', 'ruff', 'check', 'exo_rmrctc', 'test', 'bench'],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr

"""Numba's cache is keyed on the package's sources (exo_rmrctc/__init__.py): an edit of a
function that a cached kernel calls from another file reaches that kernel in the next process.

Every test works on a copy of the package, so that the engineers' edits of the checkout meanwhile
change no hash under a test's feet."""
import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

import pytest

import exo_rmrctc

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / 'exo_rmrctc'
EXTRA = 1000.0      # N m added to one joint's inverse dynamics in the copy
JOINT = 3

# One ReferenceModel tick (its kernel calls rigid_body.inverse_dynamics, compiled in) and the
# edited function called directly, at the same state and acceleration.
STEP = """
import json, os, sys
import numpy as np
import exo_rmrctc
from exo_rmrctc.core import LowerLimbModel
from exo_rmrctc.core import Subject
try:
    from exo_rmrctc.core.control.reference import ReferenceModel
except ModuleNotFoundError:     # before loop 1 had a module of its own
    from exo_rmrctc.core.control.controllers import ReferenceModel
from exo_rmrctc.core.model import rigid_body
model = LowerLimbModel(Subject.paper())
rm = ReferenceModel(model, [2025.0] * 7, [90.0] * 7, 0.01)
q0 = np.linspace(-0.3, 0.3, 7)
rm.reset(q0)
s = rm.step(q0 + 0.01, np.full(7, 0.5), np.full(7, -1.0))
direct = np.empty(7)
rigid_body.inverse_dynamics(model.params, q0, np.zeros(7), s.qdd, 1.0, direct)
print(json.dumps({'package': exo_rmrctc.__file__, 'step': s.tau.tolist(),
                  'direct': direct.tolist(), 'cache': os.environ.get('NUMBA_CACHE_DIR')}))
"""

WHERE = 'import os, exo_rmrctc; print(os.environ.get("NUMBA_CACHE_DIR"))'


def _copy(tmp_path):
    src = tmp_path / 'src'
    shutil.copytree(PACKAGE, src / 'exo_rmrctc', ignore=shutil.ignore_patterns('__pycache__'))
    return src


def _run(src, code, **env):
    # cwd away from the checkout, so that only PYTHONPATH finds the package
    full = dict(os.environ, PYTHONPATH=str(src))
    for key, value in env.items():
        if value is None:
            full.pop(key, None)
        else:
            full[key] = str(value)
    done = subprocess.run([sys.executable, '-c', code], cwd=src.parent, env=full,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1]


def _add_to_inverse_dynamics(rigid_body):
    text = rigid_body.read_text()
    start = text.index('def inverse_dynamics(')
    end = text.index('\n\n\n', start)
    assert 'return' not in text[start:end]     # the added line must run
    rigid_body.write_text(text[:end] + f'\n    tau[{JOINT}] += {EXTRA!r}' + text[end:])


@pytest.mark.slow
def test_a_kernel_sees_an_edit_of_a_function_it_calls_from_another_file(tmp_path):
    src = _copy(tmp_path)
    cache = tmp_path / 'numba'
    before = json.loads(_run(src, STEP, NUMBA_CACHE_DIR=cache))
    assert before['package'].startswith(str(src))
    assert before['step'] == pytest.approx(before['direct'], abs=1e-9)
    _add_to_inverse_dynamics(src / 'exo_rmrctc' / 'core' / 'model' / 'rigid_body.py')
    after = json.loads(_run(src, STEP, NUMBA_CACHE_DIR=cache))
    expected = list(before['step'])
    expected[JOINT] += EXTRA
    # Stale, the step would still give before['step'] here.
    assert after['step'] == pytest.approx(expected, abs=1e-9)
    assert after['direct'] == pytest.approx(after['step'], abs=1e-9)
    assert after['cache'] != before['cache']


def test_child_processes_agree_on_the_folder_and_take_the_hash_again(tmp_path):
    src = _copy(tmp_path)
    home = tmp_path / 'xdg'
    own = _run(src, WHERE, NUMBA_CACHE_DIR=None, XDG_CACHE_HOME=home)
    assert pathlib.Path(own).parent == home / 'exo_rmrctc' / 'numba'
    # A child inherits the parent's folder in NUMBA_CACHE_DIR: not the user's setting.
    assert _run(src, WHERE, NUMBA_CACHE_DIR=own, XDG_CACHE_HOME=home) == own
    user = tmp_path / 'user'
    theirs = _run(src, WHERE, NUMBA_CACHE_DIR=user)
    assert pathlib.Path(theirs) == user / f'exo_rmrctc-{pathlib.Path(own).name}'
    assert _run(src, WHERE, NUMBA_CACHE_DIR=theirs) == theirs
    (src / 'exo_rmrctc' / 'core' / 'edited.py').write_text('X = 1\n')
    moved = _run(src, WHERE, NUMBA_CACHE_DIR=theirs)
    assert pathlib.Path(moved).parent == user and moved != theirs


def test_numba_imported_first_still_caches_in_the_packages_folder(tmp_path):
    src = _copy(tmp_path)
    # numba has read its environment before the package sets it; no kernel is compiled here,
    # the folder is the one the kernel's cache took as it was decorated
    code = ('import numba, os; from exo_rmrctc.core.model import rigid_body; '
            'print(os.environ["NUMBA_CACHE_DIR"], rigid_body.inverse_dynamics._cache.cache_path)')
    folder, used = _run(src, code, NUMBA_CACHE_DIR=tmp_path / 'user').split()
    assert pathlib.Path(folder).parent == tmp_path / 'user'
    assert pathlib.Path(used).parent == pathlib.Path(folder)


def test_an_unwritable_cache_home_falls_back_to_a_private_temp_folder(tmp_path):
    src = _copy(tmp_path)
    blocked = tmp_path / 'a_file'
    blocked.write_text('')      # a folder under a file cannot be made, even by root
    temp = tmp_path / 'tmp'
    temp.mkdir()
    where = _run(src, WHERE, NUMBA_CACHE_DIR=None, XDG_CACHE_HOME=blocked / 'cache',
                 TMPDIR=temp)
    private = temp / f'exo_rmrctc-{os.getuid()}'
    assert pathlib.Path(where).parent == private / 'numba'
    assert private.stat().st_mode & 0o777 == 0o700


def test_only_the_most_recently_used_hash_folders_are_kept(tmp_path):
    names = [f'{i:016x}' for i in range(6)]
    for age, name in enumerate(names):
        (tmp_path / name).mkdir()
        os.utime(tmp_path / name, (time.time() - 100 * age,) * 2)
    (tmp_path / 'not-a-hash').mkdir()
    exo_rmrctc.prune_numba_caches(tmp_path, names[5], keep=3)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([names[0], names[1], names[5], 'not-a-hash'])

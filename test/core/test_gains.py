import pathlib

import numpy as np
import pytest

from exo_rmrctc.core import gains
from exo_rmrctc.core.anthropometry import Subject
from exo_rmrctc.core.controllers import JointController
from exo_rmrctc.core.controllers import ModelSample
from exo_rmrctc.core.params import DESIGNED
from exo_rmrctc.core.params import DESIGNED_REALTIME
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.trajectory import scenario

CONFIG = pathlib.Path(__file__).resolve().parents[2] / 'config'
PAPER_PID = ([1e4] * 7, [250.0] * 7, [55e3, 50e3, 5500.0, 300.0, 5500.0, 5500.0, 5500.0])


@pytest.fixture(scope='module')
def workspace():
    return gains.design_workspace(Subject.paper(), [scenario('sequential'),
                                                    scenario('simultaneous')])


@pytest.mark.parametrize('delay', [0, 1, 3])
def test_discrete_model_matches_the_controller_on_an_inertia(delay):
    # The analysis' closed-loop matrix against the real controller kernel driving an exact
    # zero-order-hold inertia: the same error sequence, step for step.
    j, h = 0.05, 1e-3
    kp, ki, kv = 300.0, 4000.0, 5.0
    a = gains.pid_closed_loop(kp, ki, kv, j, h, delay)
    x = np.zeros(a.shape[0])
    x[0] = 0.01                                   # plant 10 mrad off the model
    jc = JointController([kp] * 7, [ki] * 7, [kv] * 7, [1e9] * 7, h)
    zero = np.zeros(7)
    sample = ModelSample(0.0, zero, zero, zero, zero)
    p, w = 0.01, 0.0
    queue = [0.0] * delay            # commands computed but not yet in effect
    for _ in range(200):
        u = jc.step(0.0, sample, np.full(7, p), np.full(7, w))[0]
        queue.append(u)
        applied = queue.pop(0)
        p, w = p + h * w + h * h / (2 * j) * applied, w + h / j * applied
        x = a @ x
        assert x[0] == pytest.approx(p, abs=1e-12)
        assert x[1] == pytest.approx(w, abs=1e-10)


def test_small_step_poles_map_to_continuous_ones():
    omega, j, h = 20.0, 0.3, 1e-5
    kp, ki, kv = gains.pid_gains(omega, j)
    z = np.linalg.eigvals(gains.pid_closed_loop(kp, ki, kv, j, h, 0))
    np.testing.assert_allclose(np.abs(z), np.exp(-omega * h), rtol=1e-4)


@pytest.mark.parametrize('delay, shipped, path', [
    (gains.DESIGN_DELAY, DESIGNED, 'default.yaml'),
    (gains.REALTIME_DELAY, DESIGNED_REALTIME, 'realtime.yaml')])
def test_shipped_gains_are_the_design(workspace, delay, shipped, path):
    designed = gains.design_all(*workspace, 1e-3, 1e-2, delay=delay)
    config = load_config(CONFIG / path)
    for node, values in designed.items():
        for name, value in values.items():
            np.testing.assert_allclose(shipped[node][name], value, rtol=1e-3,
                                       err_msg=f'{node}.{name}')
            np.testing.assert_allclose(config[node][name], value, rtol=1e-3,
                                       err_msg=f'{path} {node}.{name}')


def test_realtime_gains_tolerate_eight_periods_of_delay(workspace):
    jc = DESIGNED_REALTIME['joint_controller']
    for j in range(7):
        r = gains.analyse_pid('j', jc['kp'][j], jc['ki'][j], jc['kv'][j], *
                              (w[j] for w in workspace), 1e-3, delay=gains.REALTIME_DELAY)
        assert r.stable and r.gain_margin >= 2.0
        fast = DESIGNED['joint_controller']
        r = gains.analyse_pid('j', fast['kp'][j], fast['ki'][j], fast['kv'][j], *
                              (w[j] for w in workspace), 1e-3, delay=gains.REALTIME_DELAY)
        assert not r.stable        # why real time needs its own set (docs/gains.md)


def test_shipped_gains_are_robustly_stable(workspace):
    cfg = load_config()
    j_min, j_max = workspace
    jc = cfg['joint_controller']
    for j in range(7):
        r = gains.analyse_pid('j', jc['kp'][j], jc['ki'][j], jc['kv'][j], j_min[j], j_max[j],
                              1e-3)
        assert r.stable and r.gain_margin >= 2.0 and r.lower_margin <= 0.5
        m = gains.analyse_model('j', cfg['model_node']['kp'][j], cfg['model_node']['kv'][j],
                                1e-2)
        assert m.stable and m.gain_margin >= 2.0


def test_table5_gains_are_unstable_as_sampled_loops(workspace):
    j_min, j_max = workspace
    for j in range(7):
        r = gains.analyse_pid('j', PAPER_PID[0][j], PAPER_PID[1][j], PAPER_PID[2][j],
                              j_min[j], j_max[j], 1e-3)
        assert not r.stable
    assert not gains.analyse_model('j', 500.0, 7500.0, 1e-2).stable
    assert not gains.analyse_model('j', 7500.0, 500.0, 1e-2).stable   # swapped: still not
    # ... while in continuous time (Tables 3-4) any positive gains are stable:
    kp, ki, kv = PAPER_PID[0][0], PAPER_PID[1][0], PAPER_PID[2][0]
    roots = np.roots([j_max[0], kv, kp, ki])
    assert np.all(roots.real < 0)

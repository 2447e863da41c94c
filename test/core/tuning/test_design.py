"""The designed gains (core/tuning/design.py): the shipped gains are the design, and robust."""
import pathlib

import numpy as np
import pytest

from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.params import DESIGNED
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.tuning import design as gain_design
from exo_rmrctc.core.tuning import stability

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'
# the shipped real-time gains (config/realtime.yaml): the design for REALTIME_DELAY periods
REALTIME = load_config(CONFIG / 'realtime.yaml')


def test_small_step_poles_map_to_continuous_ones():
    omega, j, h = 20.0, 0.3, 1e-5
    kp, ki, kv = gain_design.pid_gains(omega, j)
    z = np.linalg.eigvals(stability.pid_closed_loop(kp, ki, kv, j, h, 0))
    np.testing.assert_allclose(np.abs(z), np.exp(-omega * h), rtol=1e-4)


@pytest.mark.parametrize('delay, path', [(stability.DESIGN_DELAY, 'default.yaml'),
                                         (stability.REALTIME_DELAY, 'realtime.yaml')])
def test_shipped_gains_are_the_design(workspace, delay, path):
    # each law designs its own loop's gains, as `exo-rmrctc gains --design` does: Eq 54's PID
    # and CTC's PD (in the joint controller's ctc_kp, ctc_kv), and loop 1's
    config = load_config(CONFIG / path)
    jc = config['joint_controller']
    m_kp, m_kv, _omega = gain_design.design_model(1e-2)
    designed = {'joint_controller': {
        **by_name('rmrctc').sampled_loop(jc).design(workspace, 1e-3, delay, None),
        **by_name('ctc').sampled_loop(jc).design(workspace, 1e-3, delay, None)},
        'model_node': {'kp': [m_kp] * 7, 'kv': [m_kv] * 7}}
    assert set(designed['joint_controller']) == {'kp', 'ki', 'kv', 'ctc_kp', 'ctc_kv'}
    # the built-in defaults keep CTC's own under DESIGNED['ctc']
    built_in = {('joint_controller', 'ctc_kp'): ('ctc', 'kp'),
                ('joint_controller', 'ctc_kv'): ('ctc', 'kv')}
    for node, values in designed.items():
        for name, value in values.items():
            if path == 'default.yaml':             # the built-in defaults are that file's
                section, param = built_in.get((node, name), (node, name))
                np.testing.assert_allclose(DESIGNED[section][param], value, rtol=1e-3,
                                           err_msg=f'{node}.{name}')
            np.testing.assert_allclose(config[node][name], value, rtol=1e-3,
                                       err_msg=f'{path} {node}.{name}')


def test_realtime_gains_tolerate_the_real_time_delays(workspace):
    rt, fast = REALTIME['joint_controller'], DESIGNED['joint_controller']
    gain = [rt[k] for k in ('kp', 'ki', 'kv')]
    assert stability.coupled_check(*gain, workspace, 1e-3, delay=stability.REALTIME_DELAY).stable
    # at nominal gains, up to 8 periods late on the subject the gains are tuned for
    tuned = [i for i in range(len(workspace.inverse)) if i not in set(workspace.nominal)]
    assert stability.coupled_worst(*gain, workspace.inverse, 1e-3, range(9), factors=(1.0,),
                               poses=tuned, first_unstable=True).stable
    # why real time needs its own set (docs/gains.md, "Real-time gains")
    assert not stability.coupled_worst(fast['kp'], fast['ki'], fast['kv'], workspace.inverse, 1e-3,
                                   [stability.REALTIME_DELAY], first_unstable=True).stable


def test_shipped_gains_are_robustly_stable(workspace):
    cfg = load_config()
    jc = cfg['joint_controller']
    for j in range(7):
        r = stability.analyse_pid('j', jc['kp'][j], jc['ki'][j], jc['kv'][j], workspace.j_min[j],
                              workspace.j_max[j], 1e-3)
        assert r.stable and r.gain_margin >= 2.0 and r.lower_margin <= 0.5
        m = stability.analyse_model('j', cfg['model_node']['kp'][j], cfg['model_node']['kv'][j],
                                1e-2)
        assert m.stable and m.gain_margin >= 2.0
    assert stability.coupled_check(jc['kp'], jc['ki'], jc['kv'], workspace, 1e-3).stable

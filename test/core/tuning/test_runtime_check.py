"""The fast stability check of run-time gain changes (core/tuning/runtime_check.py): the
shipped gains pass it, destabilising ones are refused, and what it calls unstable is
unstable in the analysis it stands for."""
import pathlib

import numpy as np
import pytest

from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.control.laws import CONTROLLER_NAMES
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import model_subject
from exo_rmrctc.core.tuning import stability
from exo_rmrctc.core.tuning.runtime_check import model_refusal
from exo_rmrctc.core.tuning.runtime_check import RuntimeCheck
from exo_rmrctc.core.tuning.workspace import range_of_motion_poses

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'
SHIPPED = {'default': None, 'realistic': CONFIG / 'realistic.yaml',
           'realtime': [CONFIG / 'default.yaml', CONFIG / 'realtime.yaml']}
_CHECKS = {}


def _check(config, controller):
    """(joint_controller parameters, RuntimeCheck) of a shipped file and controller."""
    key = (config, controller)
    if key not in _CHECKS:
        p = load_config(SHIPPED[config],
                        overrides={'/**': {'controller': controller}})['joint_controller']
        law = by_name(controller)
        _CHECKS[key] = p, RuntimeCheck(law.sampled_loop, law.gains, p, model_subject(p))
    return _CHECKS[key]


def _scaled(p, names, factor):
    return {name: [factor * v for v in p[name]] for name in names}


@pytest.mark.parametrize('controller', CONTROLLER_NAMES)
@pytest.mark.parametrize('config', sorted(SHIPPED))
def test_the_shipped_gains_pass(config, controller):
    p, check = _check(config, controller)
    names = check.names
    assert names and set(names) <= set(p)
    radius, _where = check.worst(p)
    assert radius < 1.0
    assert check.refusal(p, {name: p[name] for name in names}) is None
    # the delay checked: at least the law's design delay
    assert check.delay >= check.least_delay


def test_the_realistic_pid_is_checked_for_its_own_delay():
    # config/realistic.yaml's plant has one period of delay; its PID's gains hold for it on
    # the check's cases, so every change must too
    assert _check('realistic', 'rmrctc')[1].delay >= 1
    assert _check('realistic', 'rmrctc-observer')[1].delay >= stability.OBSERVER_DELAY


@pytest.mark.parametrize('change', [
    {'observer_kp': [1e9] * 7},
    {'observer_kp': [1.6e5] * 7, 'observer_kv': [0.0] * 7},
])
def test_destabilising_observer_gains_are_refused(change):
    p, check = _check('realistic', 'rmrctc-observer')
    reason = check.refusal(dict(p, **change), change)
    assert reason is not None
    assert reason.startswith(' and '.join(change) + ' must keep the sampled loop stable')
    assert reason.endswith(')') and f'({next(iter(change))}: [' in reason


@pytest.mark.parametrize('config', ['default', 'realistic'])
def test_kp_times_50_is_refused_and_the_reason_names_it(config):
    p, check = _check(config, 'rmrctc')
    change = _scaled(p, ['kp'], 50.0)
    reason = check.refusal(dict(p, **change), change)
    assert reason is not None and reason.startswith('kp must keep the sampled loop stable')
    assert f'(kp: [{change["kp"][0]:g}, ' in reason


def test_a_change_within_the_design_is_accepted():
    for config, controller, names in (('default', 'rmrctc', ('kp', 'ki', 'kv')),
                                      ('realistic', 'rmrctc-observer',
                                       ('observer_kp', 'observer_kv'))):
        p, check = _check(config, controller)
        change = _scaled(p, names, 0.8)
        assert check.refusal(dict(p, **change), change) is None


def test_a_change_that_holds_only_without_delay_is_refused():
    # config/realtime.yaml's PID holds for 4 periods of delay on these cases; x6 holds at
    # none but not at one, so it is refused: a change never tolerates less delay than the start
    p, check = _check('realtime', 'rmrctc')
    assert check.delay == stability.REALTIME_DELAY
    change = _scaled(p, ('kp', 'ki', 'kv'), 6.0)
    proposed = dict(p, **change)
    assert check._worst(proposed, [0])[0] < 1.0
    reason = check.refusal(proposed, change)
    assert reason is not None and 'delay 0 ' not in reason


def test_the_hold_mode_pd_is_checked_with_kp_and_kv():
    # with rmrctc the hold mode takes kp and kv; an integral that keeps the PID's loop
    # stable does not help the hold's PD, which has none
    p, check = _check('default', 'rmrctc')
    assert check.hold and not _check('realistic', 'rmrctc-observer')[1].hold
    loops = [what for what, *_rest in check._loops(p)]
    assert loops == ['loop', 'hold']


def test_what_it_refuses_is_unstable_in_the_coupled_analysis():
    # the worst case it names, recomputed from the full coupled loop at that pose
    p, check = _check('default', 'rmrctc')
    change = _scaled(p, ['kp'], 50.0)
    proposed = dict(p, **change)
    radius, where = check.worst(proposed)
    assert radius >= 1.0
    poses = range_of_motion_poses(levels=2)
    label = where.split('pose ')[1].split(' deg')[0]
    pose = next(q for q in poses if ' '.join(f'{v:.0f}' for v in np.degrees(q)) == label)
    from exo_rmrctc.core.model.dynamics import LowerLimbModel
    m_inv = np.linalg.inv(LowerLimbModel(model_subject(p)).mass_matrix(pose))
    full = stability.coupled_worst(proposed['kp'], p['ki'], p['kv'], [m_inv], check.h, [0],
                                   factors=(1.0,))
    assert full.radius == pytest.approx(radius, rel=1e-9)


def test_loop_1_gains():
    p = load_config()['model_node']
    h = p['base_period_s'] * p['model_rate_ratio']
    assert model_refusal(p['kp'], p['kv'], h, {'kp': p['kp']}) is None
    kp = [1e6] * 7
    reason = model_refusal(kp, p['kv'], h, {'kp': kp})
    assert reason.startswith('kp must keep the reference model stable')
    assert reason.endswith('(kp: [1e+06, 1e+06, 1e+06, 1e+06, 1e+06, 1e+06, 1e+06])')

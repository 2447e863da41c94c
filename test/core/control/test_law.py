"""The joint-law seam (core/control/law.py): every row's law provides the interface, and a new
law that is a class of its own, with its row, runs offline and in the gain report with no
other module changed."""
import inspect

import numpy as np
import pytest

from exo_rmrctc.analysis import gain_report
from exo_rmrctc.core.control import laws
from exo_rmrctc.core.control.law import gain_array
from exo_rmrctc.core.control.law import JointLaw
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.core.tuning.sampled import PidLoop

INTERFACE = [name for name, _ in inspect.getmembers(JointLaw) if not name.startswith('_')]


@pytest.mark.parametrize('name', laws.CONTROLLER_NAMES)
def test_every_rows_law_provides_the_interface(name):
    row = laws.by_name(name)
    config = load_config(overrides={'/**': {'controller': name}})
    setup = build_setup(config)
    law = row.joint_controller(config['joint_controller'], setup.friction, setup.model)
    missing = [attr for attr in INTERFACE + list(JointLaw.__annotations__)
               if not hasattr(law, attr)]
    assert not missing, f'{type(law).__name__} lacks {missing}'
    assert row.needs_mass == law.needs_mass
    assert hasattr(row.sampled_loop(config['joint_controller']), 'sections')


class _ModelPd:
    """A throwaway law, written here as a new one would be: tau = tau_M + Kp e + Kv e_dot on
    the model's motion between ticks (Eq 54 without integral and tau_f), stepped in Python."""

    needs_mass = False
    kernel_args = None
    hold = False

    def __init__(self, kp, kv, limit):
        self.kp, self.kv, self.limit = gain_array('kp', kp), gain_array('kv', kv), limit
        self.model_position, self.model_velocity = np.zeros(7), np.zeros(7)

    @classmethod
    def build(cls, row, p, friction, model):
        kp, _ki, kv = row.pid_gains(p)
        return cls(kp, kv, np.asarray(p['effort_limit']))

    @classmethod
    def needs_mass_for(cls, row):
        return False

    @classmethod
    def sampled_loop(cls, row, p):
        kp, _ki, kv = row.pid_gains(p)
        return PidLoop(kp, np.zeros(7), kv, names=row.gains)

    def step(self, t, sample, q, qd):
        dt = t - sample.t
        self.model_position[:] = sample.q + sample.qd * dt + 0.5 * sample.qdd * dt * dt
        self.model_velocity[:] = sample.qd + sample.qdd * dt
        tau = sample.tau + self.kp * (self.model_position - q) \
            + self.kv * (self.model_velocity - qd)
        return np.clip(tau, -self.limit, self.limit)

    def reset(self):
        """No state between steps."""

    def set_gains(self, kp=None, ki=None, kv=None):
        self.kp[:] = self.kp if kp is None else gain_array('kp', kp)
        self.kv[:] = self.kv if kv is None else gain_array('kv', kv)

    def figures(self):
        return {}


def _config(name):
    # Eq 54's PID without its integral and tau_f: what the throwaway law computes
    config = load_config(overrides={'joint_controller': {'ki': [0.0] * 7,
                                                         'friction_feedforward': False}})
    config['/**']['controller'] = name
    return config


@pytest.mark.slow
def test_a_new_law_class_runs_offline_and_in_the_gain_report(monkeypatch):
    monkeypatch.setitem(laws.LAWS, 'model-pd', laws.Law(
        'model-pd', 'a PD on the model motion', joint=_ModelPd, gains=('kp', None, 'kv'),
        friction_feedforward=False))
    config = _config('model-pd')
    new = simulate(build_setup(config), duration=0.6)
    assert new.meta['controller'] == 'model-pd'
    # stepped from Python (no ControllerArgs), it computes what Eq 54's compiled kernel does
    # with the same gains
    same = simulate(build_setup(_config('rmrctc')), duration=0.6)
    np.testing.assert_allclose(new.q, same.q, atol=1e-9)
    np.testing.assert_allclose(new.tau_cmd, same.tau_cmd, atol=1e-6)
    # its sampled loop is Eq 54's PID's without the integral: the same report, under its name
    lines, stable = gain_report.report(config, delay=0)
    eq54, eq54_stable = gain_report.report(_config('rmrctc'), delay=0)
    assert lines[0].startswith(f'configuration: {config.source}; controller model-pd')
    assert lines[1:-1] == eq54[1:-1] and stable == eq54_stable
    assert any(line.startswith('loop 2, all joints at once') for line in lines)
    with pytest.raises(ValueError, match='integral gain'):     # a PD: no PID design for it
        gain_report.designed(config, delay=0)

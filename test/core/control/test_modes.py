"""The joint controller's operating modes (core/control/modes.py) through its loop, with chosen
times: each mode's torque, the ramp between modes, and the return to tracking."""
import numpy as np
import pytest

from exo_rmrctc.core.control.modes import MODES
from exo_rmrctc.core.loops.controller import ControllerLoop
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.io.arrays import Stamped

MS = 1_000_000


@pytest.fixture(scope='module')
def config():
    return load_config(overrides={'/**': {'scenario': 'simultaneous'}})


@pytest.fixture(scope='module')
def setup(config):
    return build_setup(config)


def _tick(n, t, pose):
    z = np.zeros(n)
    return Stamped(float(t), {'position': np.full(n, pose), 'velocity': z.copy(),
                              'acceleration': z.copy(), 'effort': z.copy()})


class _Run:
    """A real-time controller loop fed a still leg at q with model ticks at 100 Hz, the model
    at rest where the leg starts."""

    def __init__(self, config, setup, q, qd):
        p = config['joint_controller']
        self.loop = ControllerLoop(p, setup, schedule_from(p))
        self.q, self.qd, self.k = q, qd, 0
        self.pose = float(q[0])       # the model's, where the leg starts
        self.p = p

    def step(self, count=1):
        out = None
        for _ in range(count):
            if self.k % 10 == 0:
                self.loop.on_model(_tick(self.loop.n, self.k * 1e-3, self.pose))
            answer = self.loop.on_state(self.k * MS, None, self.q, self.qd, self.k * MS)
            out = answer.commands[-1][1] if answer.commands else out
            self.k += 1
        return out


def test_each_mode_commands_its_own_torque_after_its_ramp(config, setup):
    n = 7
    q, qd = np.full(n, 0.1), np.full(n, 0.02)
    run = _Run(config, setup, q, qd)
    ramp = int(run.p['resume_ramp_s'] * 1e3)
    run.step(ramp + 50)                                    # past the start-up ramp
    gravity = np.clip(setup.model.gravity(q), -np.asarray(run.p['effort_limit']),
                      run.p['effort_limit'])
    assert run.loop.request_mode('zero_torque')[0]
    run.step(ramp + 2)
    np.testing.assert_array_equal(run.step(), 0.0)
    assert run.loop.request_mode('gravity_compensation')[0]
    run.step(ramp + 2)
    np.testing.assert_allclose(run.step(), gravity, atol=1e-9)
    # hold: the pose at the switch, with the PID's kp and kv about it
    assert run.loop.request_mode('hold')[0]
    run.step(ramp + 2)
    run.q = q + 0.01
    expected = setup.model.gravity(run.q) + np.asarray(run.p['kp']) * (q - run.q) \
        - np.asarray(run.p['kv']) * qd
    expected = np.clip(expected, -np.asarray(run.p['effort_limit']), run.p['effort_limit'])
    np.testing.assert_allclose(run.step(), expected, atol=1e-9)
    diag = run.loop.diagnostics()
    assert diag['operating_mode'] == 'hold' and diag['mode'] == 'running (hold)'
    assert diag['mode_switches'] == 3


def test_a_switch_blends_linearly_from_the_old_modes_torque(config, setup):
    n = 7
    q, qd = np.full(n, 0.1), np.zeros(n)
    run = _Run(config, setup, q, qd)
    ramp = int(run.p['resume_ramp_s'] * 1e3)
    run.step(ramp + 50)
    assert run.loop.request_mode('gravity_compensation')[0]
    run.step(ramp + 2)
    gravity = run.step()
    assert run.loop.request_mode('zero_torque')[0]
    first = run.step()              # the switch is taken at this state: alpha 0
    run.step(ramp // 2 - 1)
    half = run.step()
    np.testing.assert_allclose(first, gravity, atol=1e-9)
    np.testing.assert_allclose(half, 0.5 * gravity, atol=1e-9)


def test_back_to_track_away_from_the_model_restarts_it_from_the_measured_pose(config, setup):
    n = 7
    run = _Run(config, setup, np.full(n, 0.05), np.zeros(n))
    run.step(300)
    assert run.loop.request_mode('zero_torque')[0]
    run.step(50)
    run.q = np.full(n, 0.3)                         # the wearer moved the leg
    assert run.loop.request_mode('track')[0]
    asked = []
    for _ in range(5):
        if run.loop.modes.name != 'track' or not asked:
            k = run.k
            answer = run.loop.on_state(k * MS, None, run.q, run.qd, k * MS)
            run.k += 1
            if answer.restart is not None:
                asked.append(answer.restart)
    assert asked and np.allclose(asked[0][1], run.q)
    assert run.loop.modes.name == 'track' and run.loop.restart.restarts == 1


def test_bad_requests_are_refused_and_named(config, setup):
    run = _Run(config, setup, np.zeros(7), np.zeros(7))
    assert run.loop.request_mode('hold') == (False, 'no joint state yet: nothing to hold')
    ok, why = run.loop.request_mode('sprint')
    assert not ok and why == f"mode must be one of {', '.join(MODES)} (mode: 'sprint')"


def test_the_following_error_check_is_off_outside_track(config, setup):
    n = 7
    run = _Run(config, setup, np.full(n, 0.05), np.zeros(n))
    run.step(300)
    assert run.loop.request_mode('zero_torque')[0]
    run.step(5)
    run.q = np.full(n, 0.05 + np.radians(30))        # far from the model: no fault
    run.step(100)
    assert run.loop.following_faults == 0 and run.loop.supervisor.mode == 'running'

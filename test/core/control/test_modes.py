"""The joint controller's operating modes (core/control/modes.py) through its loop, with chosen
times: each mode's torque, the ramp between modes, and the return to tracking."""
import itertools

import numpy as np
import pytest

from exo_rmrctc.core.control.modes import MODES
from exo_rmrctc.core.loops.controller import ControllerLoop
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.safety.supervisor import damping_torque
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
    return Stamped(float(t), {'position': np.full(n, 1.0) * pose, 'velocity': z.copy(),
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


def test_back_to_track_away_from_the_model_keeps_the_mode_until_the_model_restarts(config,
                                                                                   setup):
    """The wearer moved the leg away from the model in gravity compensation: back to track,
    the model restarts from the measured pose, gravity compensation holds the leg until the
    restarted model's first tick, and track then blends in from the torque applied."""
    n = 7
    run = _Run(config, setup, np.full(n, 0.05), np.zeros(n))
    ramp = int(run.p['resume_ramp_s'] * 1e3)
    run.step(300)
    assert run.loop.request_mode('gravity_compensation')[0]
    run.step(ramp + 10)
    run.q = np.clip(np.full(n, 0.3), *position_limits())   # the wearer moved the leg
    gravity = np.clip(setup.model.gravity(run.q), -np.asarray(run.p['effort_limit']),
                      run.p['effort_limit'])
    np.testing.assert_allclose(run.step(), gravity, atol=1e-9)
    assert run.k % 10 == 1                          # the next tick is 9 states away
    assert run.loop.request_mode('track')[0]
    k = run.k
    answer = run.loop.on_state(k * MS, None, run.q, run.qd, k * MS)
    run.k += 1
    assert answer.restart is not None and np.allclose(answer.restart[1], run.q)
    np.testing.assert_allclose(answer.commands[0][1], gravity, atol=1e-9)
    assert run.loop.modes.name == 'gravity_compensation' and run.loop.restart.under_way
    assert run.loop.supervisor.mode == 'running'
    run.pose = run.q                                # the model takes the restart
    commands = [run.step() for _ in range(8)]       # the ticks before: the old model's
    np.testing.assert_allclose(commands, [gravity] * 8, atol=1e-9)
    assert run.loop.modes.name == 'gravity_compensation'
    first = run.step()                              # the restarted model's tick
    assert run.loop.modes.name == 'track' and not run.loop.restart.under_way
    np.testing.assert_allclose(first, gravity, atol=1e-9)
    blend = [first] + [run.step() for _ in range(ramp + 20)]
    assert np.abs(np.diff(blend, axis=0)).max() < 3.0
    assert run.loop.following_faults == 0 and run.loop.restart.restarts == 1
    assert run.loop.supervisor.safe_entries == 0    # never safe since its start


def test_after_an_estop_the_safe_torque_holds_through_a_return_to_tracks_restart(config,
                                                                               setup):
    n = 7
    run = _Run(config, setup, np.full(n, 0.05), np.full(n, 0.3))
    safe = damping_torque(run.qd, run.p['safe_damping'], run.p['effort_limit'])
    run.step(300)
    assert run.loop.request_mode('gravity_compensation')[0]
    run.step(211)
    run.q = np.clip(np.full(n, 0.3), *position_limits())
    assert run.loop.request_mode('track')[0]
    run.step()
    assert run.loop.restart.under_way and run.loop.modes.name == 'gravity_compensation'
    run.loop.estop.on_message(True)
    np.testing.assert_allclose(run.step(), safe)
    run.loop.estop.on_message(False)
    assert run.loop.reset()[0]
    # released, but the model has not restarted: the safe torque, not gravity compensation
    held = [run.step() for _ in range(7)]
    np.testing.assert_allclose(held, [safe] * 7)
    assert run.loop.supervisor.mode != 'running'
    run.pose = run.q                                # the restarted model's tick
    first = run.step()
    assert run.loop.modes.name == 'track' and run.loop.supervisor.mode == 'running'
    np.testing.assert_allclose(first, safe, atol=1e-9)   # the ramp from the safe torque
    assert run.loop.supervisor.ramp.since is not None


def _switches(config, setup, first, second, qd=0.02):
    """A still leg tracking, then `first` (unless track), ramp_s + 10 ms later `second` and
    30 ms after that `first` again: every command from the first switch on."""
    n = 7
    run = _Run(config, setup, np.full(n, 0.1), np.full(n, qd))
    ramp = int(run.p['resume_ramp_s'] * 1e3)
    run.step(ramp + 50)
    commands = [run.step()]
    if first != 'track':
        assert run.loop.request_mode(first)[0]
    commands += [run.step() for _ in range(ramp + 10)]
    assert run.loop.request_mode(second)[0]
    commands += [run.step() for _ in range(30)]
    assert run.loop.request_mode(first)[0]
    commands += [run.step() for _ in range(ramp + 10)]
    return run, np.array(commands)


@pytest.mark.parametrize('first, second', list(itertools.permutations(MODES, 2)))
def test_a_switch_30_ms_after_a_switch_blends_from_the_torque_applied(config, setup, first,
                                                                      second):
    run, commands = _switches(config, setup, first, second)
    ramp = int(run.p['resume_ramp_s'] * 1e3)
    steps = np.abs(np.diff(commands, axis=0)).max(axis=1)
    assert steps.max() < 3.0, (steps.argmax(), steps.max())
    # at the second switch, the blend starts from the torque being applied, not from the
    # first mode's own torque: the switch back's first command is the one before it
    back = 1 + ramp + 10 + 30
    np.testing.assert_allclose(commands[back], commands[back - 1], atol=1e-9)
    # and the first mode's own torque once its ramp is over
    assert run.loop.modes.name == first and run.loop.supervisor.ramp.since is None
    if first != 'track':
        q, qd = run.q, run.qd
        law = run.loop.modes._law(first, q, qd, None)
        np.testing.assert_allclose(commands[-1], law, atol=1e-9)


def test_a_switch_during_the_safe_torques_ramp_is_continuous(config, setup):
    n = 7
    run = _Run(config, setup, np.full(n, 0.1), np.full(n, 0.5))   # the damping law matters
    ramp = int(run.p['resume_ramp_s'] * 1e3)
    commands = [run.step() for _ in range(ramp // 2)]             # half way up from it
    assert run.loop.supervisor.ramp.since is not None
    assert run.loop.request_mode('zero_torque')[0]
    commands += [run.step() for _ in range(ramp + 10)]
    steps = np.abs(np.diff(commands, axis=0)).max(axis=1)
    assert steps.max() < 3.0, (steps.argmax(), steps.max())
    np.testing.assert_allclose(commands[ramp // 2], commands[ramp // 2 - 1], atol=1e-9)
    np.testing.assert_array_equal(commands[-1], 0.0)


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

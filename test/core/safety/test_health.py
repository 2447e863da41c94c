"""The diagnostic level of each node's loop in each state of docs/safety.md's table, and the
operator heartbeat, with chosen times."""
import numpy as np
import pytest

from exo_rmrctc.core.loops.controller import ControllerLoop
from exo_rmrctc.core.loops.model import ModelLoop
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.loops.timing import PeriodStats
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.safety import health
from exo_rmrctc.core.safety.actuator_guard import ActuatorGuard
from exo_rmrctc.core.safety.health import ERROR
from exo_rmrctc.core.safety.health import OK
from exo_rmrctc.core.safety.health import STALE
from exo_rmrctc.core.safety.health import WARN
from exo_rmrctc.core.safety.supervisor import damping_torque
from exo_rmrctc.io.arrays import Stamped

MS = 1_000_000
N = 2
LIMIT, DAMPING = np.array([10.0, 10.0]), np.array([1.0, 1.0])
Q, QD = np.zeros(N), np.array([0.5, -0.5])
DT = 0.001


def _guard(heartbeat=0.0):
    return ActuatorGuard(LIMIT, DAMPING, 0.05, 0.2, lower=np.full(N, -1.0),
                         upper=np.full(N, 1.0), heartbeat_timeout_s=heartbeat,
                         thermal=(LIMIT / 3, 60.0, 0.8))


def _level(status):
    return health.LEVEL_NAMES[status.level]


def test_the_drivers_levels():
    guard = _guard()
    assert _level(guard.status(0.0)) == 'STALE'            # no command yet
    command = np.ones(N)
    guard.accept(command, None, 0.0)
    guard.torque(0.001, Q, QD, command, DT)
    assert guard.status(0.001) == health.Status(OK, '')
    guard.torque(0.1, Q, QD, command, DT)                 # past command_timeout_s
    status = guard.status(0.1)
    assert status.level == WARN and 'commands timed out' in status.message
    guard.torque(1.2, Q, QD, command, DT)                 # gone for longer than LOST_AFTER_S
    status = guard.status(1.2)
    assert status.level == ERROR and 'commands lost' in status.message
    guard.accept(None, 'non_finite', 1.3)
    guard.accept(command, None, 1.3)
    guard.torque(1.3, Q, QD, command, DT)
    status = guard.status(1.3)
    assert status.level == WARN and '1 commands rejected' in status.message
    assert guard.status(1.3).level == OK                  # none since the last report
    guard.estop.on_message(True)
    guard.torque(1.31, Q, QD, command, DT)
    assert guard.status(1.31) == health.Status(ERROR, 'e-stop latched')
    guard.estop.on_message(False)
    assert guard.reset(1.32)[0]
    guard.stop()
    guard.accept(command, None, 1.4)
    np.testing.assert_allclose(guard.torque(1.4, Q, QD, command, DT),
                               damping_torque(QD, DAMPING, LIMIT))
    assert guard.status(1.4).level == ERROR and 'stopping' in guard.status(1.4).message


def test_a_heartbeat_that_stops_means_the_safe_torque_until_it_beats_and_is_reset():
    guard = _guard(heartbeat=0.2)
    command = np.ones(N)
    safe = damping_torque(QD, DAMPING, LIMIT)
    guard.accept(command, None, 0.0)
    # before its first beat the leg waits for it, nothing latched
    np.testing.assert_allclose(guard.torque(0.0, Q, QD, command, DT), safe)
    assert guard.status(0.0).level == STALE and not guard.heartbeat.latched
    t = 0.0
    for t in np.arange(0.01, 1.0, 0.01):              # beats at 100 Hz, commands at 1 kHz
        guard.on_heartbeat(True, t)
        guard.accept(command, None, t)
        guard.torque(t, Q, QD, command, DT)
    np.testing.assert_allclose(guard.torque(t, Q, QD, command, DT), command)
    last = t
    guard.accept(command, None, last + 0.2)
    np.testing.assert_allclose(guard.torque(last + 0.2, Q, QD, command, DT), command)
    guard.accept(command, None, last + 0.201)
    np.testing.assert_allclose(guard.torque(last + 0.201, Q, QD, command, DT), safe)
    assert guard.status(last + 0.201) == health.Status(ERROR, 'operator heartbeat lost')
    assert guard.reset(last + 0.3) == (False, 'e-stop was not engaged; heartbeat not '
                                       'beating: start the operator device first')
    guard.on_heartbeat(True, last + 0.4)                     # back, but latched
    guard.accept(command, None, last + 0.4)
    np.testing.assert_allclose(guard.torque(last + 0.4, Q, QD, command, DT), safe)
    assert guard.reset(last + 0.41)[0]
    guard.on_heartbeat(True, last + 0.45)
    guard.accept(command, None, last + 0.45)
    guard.torque(last + 0.45, Q, QD, command, DT)              # the resume ramp begins
    guard.on_heartbeat(True, last + 0.65)
    guard.accept(command, None, last + 0.65)
    np.testing.assert_allclose(guard.torque(last + 0.65, Q, QD, command, DT), command)
    # a false beat (the hold-to-run button let go) is a loss at once
    guard.on_heartbeat(False, last + 0.66)
    guard.accept(command, None, last + 0.66)
    np.testing.assert_allclose(guard.torque(last + 0.66, Q, QD, command, DT), safe)
    assert guard.heartbeat.losses == 2
    assert guard.diagnostics(last + 0.66)['heartbeat_lost'] is True


def test_an_unwatched_heartbeat_is_never_lost():
    guard = _guard()
    command = np.ones(N)
    guard.accept(command, None, 0.0)
    np.testing.assert_allclose(guard.torque(0.01, Q, QD, command, DT), command)
    assert 'heartbeat_lost' not in guard.diagnostics(0.01)


@pytest.fixture(scope='module')
def config():
    return load_config(overrides={'/**': {'scenario': 'simultaneous'}})


def _tick(t, pose=0.1, n=7):
    z = np.zeros(n)
    return Stamped(float(t), {'position': np.full(n, pose), 'velocity': z.copy(),
                              'acceleration': z.copy(), 'effort': z.copy()})


def test_the_controllers_levels(config):
    p = config['joint_controller']
    loop = ControllerLoop(p, build_setup(config), schedule_from(p))
    q, qd = np.full(7, 0.1), np.zeros(7)
    assert loop.status() == health.Status(STALE, 'no model tick yet')
    for k in range(300):
        if k % 10 == 0:
            loop.on_model(_tick(k * 1e-3))
        loop.on_state(k * MS, None, q, qd, k * MS)
    assert loop.status().level == OK
    for k in range(300, 361):                   # the model stale: safe torque
        loop.on_state(k * MS, None, q, qd, k * MS)
    status = loop.status()
    assert status.level == WARN and 'model ticks timed out (0.07 s)' in status.message
    for k in range(361, 1401):                  # gone past LOST_AFTER_S
        loop.on_state(k * MS, None, q, qd, k * MS)
    assert loop.status().level == ERROR and 'model ticks lost' in loop.status().message
    loop.on_model(None, 'malformed')
    loop.on_model(_tick(1.4))
    loop.on_state(1401 * MS, None, q, qd, 1401 * MS)
    status = loop.status()
    assert status.level == WARN and '1 inputs rejected' in status.message
    loop.estop.on_message(True)
    loop.on_state(1402 * MS, None, q, qd, 1402 * MS)
    assert loop.status() == health.Status(ERROR, 'e-stop latched')


def _tracked_300_ms(config):
    """A controller loop that has tracked states at rest for 300 ms, with its model ticking
    every 10 ms: (loop, q, qd)."""
    p = config['joint_controller']
    loop = ControllerLoop(p, build_setup(config), schedule_from(p))
    q, qd = np.full(7, 0.1), np.zeros(7)
    for k in range(300):
        if k % 10 == 0:
            loop.on_model(_tick(k * 1e-3))
        loop.on_state(k * MS, None, q, qd, k * MS)
    return loop, q, qd


def test_a_following_error_fault_is_an_error(config):
    loop, q, qd = _tracked_300_ms(config)
    loop.on_model(_tick(0.3))
    loop.on_state(300 * MS, None, q + np.radians(20), qd, 300 * MS)
    assert loop.following_faults == 1
    assert loop.status() == health.Status(ERROR, 'following-error fault')


def test_a_controller_whose_states_stopped_says_so_with_their_age(config):
    """Judged on the node's clock: states that stopped are a WARN, then an ERROR, with
    their age; after the controller's own freeze (its states and ticks stopped alike, the
    ticks read after the first state) the ERROR names the joint states, not the model ticks
    that the freeze left stale."""
    loop, q, qd = _tracked_300_ms(config)
    last = 299 * MS
    assert loop.status(last + 30 * MS) == health.Status(OK, '')      # within state_timeout_s
    assert loop.status(last + 100 * MS) == health.Status(WARN,
                                                         'joint states timed out (0.10 s)')
    assert loop.status(last + 1500 * MS) == health.Status(ERROR, 'joint states lost (1.5 s)')
    # the freeze ends: a state 2 s on, before the ticks of those 2 s are read
    loop.on_state(2299 * MS, None, q, qd, 2299 * MS)
    status = loop.status(2300 * MS)
    assert status == health.Status(ERROR, 'joint states lost (2.0 s)'), status
    for k in range(2300, 2310):                     # the ticks again; the leg at the model
        if k % 10 == 0:
            loop.on_model(_tick(k * 1e-3))
        loop.on_state(k * MS, None, q, qd, k * MS)
    assert loop.status(2310 * MS) == health.Status(OK, '')
    # the model's ticks stop while the states go on: that input is the one named
    for k in range(2310, 2380):
        loop.on_state(k * MS, None, q, qd, k * MS)
    status = loop.status(2380 * MS)
    assert status.level == WARN and 'model ticks timed out' in status.message


def test_the_model_nodes_levels(config):
    p = config['model_node']
    loop = ModelLoop(p, build_setup(config).model, schedule_from(p))
    assert loop.status(0.0) == health.Status(STALE, 'no reference yet')
    z = np.zeros(7)
    for k in range(5):
        loop.on_reference(Stamped(k * 0.01, {'position': z.copy(), 'velocity': z.copy(),
                                             'acceleration': z.copy()}), k * 0.01)
    assert loop.status(0.05) == health.Status(OK, '')
    loop.watch(int(0.3e9), 0.3)                             # the reference stale: held
    status = loop.status(0.3)
    assert status.level == WARN and 'reference timed out' in status.message
    loop.watch(int(1.3e9), 1.3)
    assert loop.status(1.3).level == ERROR and 'reference lost' in loop.status(1.3).message
    loop.on_reference(None, 1.31, 'malformed')
    assert loop.status(1.31).level == ERROR              # still lost; the reject is a WARN
    loop.on_reference(Stamped(1.32, {'position': z.copy(), 'velocity': z.copy(),
                                     'acceleration': z.copy()}), 1.32)
    loop.on_reference(None, 1.33, 'malformed')
    status = loop.status(1.33)
    assert status.level == WARN and '1 inputs rejected' in status.message


def test_recorder_trajectory_and_deadline_loop_levels():
    assert health.recording_status(0, 0).level == STALE
    assert health.recording_status(10, 0).level == OK
    assert health.recording_status(10, 3) == health.Status(WARN, '3 messages lost since the '
                                                           'last report')
    assert health.started_status(False, '~/start').level == STALE
    assert health.started_status(True, '~/start').level == OK
    stats, recent = PeriodStats(0.001), health.Recent()
    stats.skipped = health.MAX_SKIPPED_PER_REPORT
    assert health.periods_status(stats, recent).level == OK
    stats.skipped += health.MAX_SKIPPED_PER_REPORT + 1
    assert health.periods_status(stats, recent).level == WARN
    assert health.periods_status(stats, recent).level == OK      # none since


def test_the_worst_status_wins_and_stale_is_below_a_problem():
    ok, stale = health.Status(OK, ''), health.Status(STALE, 'no data')
    warn, error = health.Status(WARN, 'a'), health.Status(ERROR, 'b')
    assert health.worst(ok, stale) == stale
    assert health.worst(stale, warn) == warn
    assert health.worst(warn, error, health.Status(ERROR, 'c')) == health.Status(ERROR, 'b; c')


def test_a_report_a_period_late_names_the_nodes_own_process():
    period = 1.0
    assert health.own_stall_status(None, period).level == OK            # the first report
    assert health.own_stall_status(period + health.OWN_STALL_S, period).level == OK
    assert health.own_stall_status(period + 1.2, period) == health.Status(
        ERROR, 'this process did not run for 1.2 s')
    # beside the input it found old, at that input's level: both are named
    lost = health.input_status('joint states', 2.0, True)
    assert health.worst(health.own_stall_status(3.0, period), lost).message == (
        'this process did not run for 2.0 s; joint states lost (2.0 s)')

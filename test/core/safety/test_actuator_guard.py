"""ActuatorGuard (core/safety/actuator_guard.py) with chosen times: what any driver applies between
the commands and the actuators."""
import math

import numpy as np
import pytest

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.safety import health
from exo_rmrctc.core.safety.actuator_guard import ActuatorGuard
from exo_rmrctc.core.safety.supervisor import damping_torque

N = 3
LIMIT = np.array([10.0, 20.0, 5.0])
DAMPING = np.array([2.0, 1.0, 0.5])
LOWER, UPPER = np.full(N, -1.0), np.full(N, 1.0)
MARGIN = 0.1
INSIDE = np.zeros(N)
QD = np.array([0.5, -1.0, 2.0])
DT = 0.001         # s: one step


def _guard(**kw):
    return ActuatorGuard(LIMIT, DAMPING, command_timeout_s=0.05, resume_ramp_s=0.2,
                         lower=LOWER, upper=UPPER, margin=MARGIN, **kw)


def _fed(guard, t, command=None):
    command = np.zeros(N) if command is None else command
    assert guard.accept(command, None, t) is None
    return command


def test_commands_pass_within_the_effort_limits():
    guard = _guard()
    command = _fed(guard, 0.0, np.array([3.0, -50.0, 5.5]))
    np.testing.assert_array_equal(guard.torque(0.001, INSIDE, QD, command, DT), [3.0, -20.0, 5.0])
    assert guard.mode == 'running' and guard.commands == 1


def test_rejected_commands_are_counted_and_do_not_feed_the_watchdog():
    guard = _guard()
    for reason in ('wrong_length', 'non_finite', 'non_finite'):
        assert guard.accept(None, reason, 0.0) == reason
    assert guard.rejects.total == 3 and guard.commands == 0
    assert guard.diagnostics(0.0)['commands_rejected_non_finite'] == 2
    # never a valid command: the safe torque from the first step
    np.testing.assert_allclose(guard.torque(0.0, INSIDE, QD, np.ones(N), DT),
                               damping_torque(QD, DAMPING, LIMIT))
    assert guard.diagnostics(0.0)['command_age_ms'] == 'never'


def test_a_command_timeout_gives_the_safe_torque_then_commands_ramp_back_in():
    guard = _guard()
    command = _fed(guard, 0.0, np.full(N, 4.0))
    np.testing.assert_allclose(guard.torque(0.05, INSIDE, QD, command, DT), 4.0)   # at the limit
    safe = damping_torque(QD, DAMPING, LIMIT)
    np.testing.assert_allclose(guard.torque(0.0501, INSIDE, QD, command, DT), safe)
    assert guard.mode == 'safe' and guard.watchdog.expirations == 1
    for t, expected in ((1.0, safe), (1.1, 0.5 * (safe + 4.0)), (1.2, 4.0)):  # the ramp
        _fed(guard, t, command)
        np.testing.assert_allclose(guard.torque(t, INSIDE, QD, command, DT), expected)
    assert guard.diagnostics(1.2)['safe_mode_entries'] == 1


def test_a_command_received_before_a_stall_and_taken_after_it_is_stale():
    # commands at 1 kHz until 0.1 s; one received at 0.1005 waits in the queue through a
    # 2 s stall of the driver's process and is taken at 2.1005, after it
    guard = _guard()
    command, late = np.full(N, 4.0), np.full(N, 9.0)
    for k in range(101):
        t = k * DT
        _fed(guard, t, command)
        guard.torque(t, INSIDE, QD, command, DT)
    np.testing.assert_allclose(guard.torque(0.1, INSIDE, QD, command, DT), 4.0)
    resumed = 2.1005
    assert guard.accept(late, None, resumed, received=0.1005) == 'stale'
    assert guard.stale == 1 and guard.commands == 101
    assert guard.watchdog.last == pytest.approx(0.1)          # not fed by it
    safe = damping_torque(QD, DAMPING, LIMIT)
    np.testing.assert_allclose(guard.torque(resumed, INSIDE, QD, late, DT), safe)
    assert guard.mode == 'safe' and guard.watchdog.expirations == 1
    assert guard.diagnostics(resumed)['commands_stale'] == 1
    # the next report names the commands, by the age of the last one
    assert guard.status(resumed) == health.Status(health.ERROR, 'commands lost (2.0 s)')
    # fresh commands: the safe torque at the first, then the ramp back over resume_ramp_s
    for t, expected in ((2.102, safe), (2.202, 0.5 * (safe + 4.0)), (2.302, 4.0)):
        assert guard.accept(command, None, t, received=t - 0.0005) is None
        np.testing.assert_allclose(guard.torque(t, INSIDE, QD, command, DT), expected)
    assert guard.watchdog.expirations == 1 and guard.status(2.302).level == health.OK


def test_a_commands_age_counts_from_its_receipt_and_lockstep_has_none():
    guard = _guard()
    command = np.full(N, 4.0)
    # taken 40 ms after its receipt: fresh, but its age runs from the receipt
    assert guard.accept(command, None, 0.2, received=0.16) is None
    np.testing.assert_allclose(guard.torque(0.21, INSIDE, QD, command, DT), 4.0)
    np.testing.assert_allclose(guard.torque(0.2101, INSIDE, QD, command, DT),
                               damping_torque(QD, DAMPING, LIMIT))
    assert guard.watchdog.expirations == 1
    # a gap that ended before the report is still reported, once
    assert guard.accept(command, None, 0.22, received=0.22) is None
    guard.torque(0.22, INSIDE, QD, command, DT)
    status = guard.status(0.3)
    assert status.level == health.WARN and status.message.startswith('commands timed out')
    assert status.message.endswith(' since the last report')
    assert guard.status(0.4).level == health.OK
    # lockstep (watched=False): time stands still without commands, none is ever stale
    assert guard.accept(command, None, 10.0, received=0.0, watched=False) is None
    assert guard.stale == 0


def test_the_estop_latches_until_released_and_reset_also_without_a_watchdog():
    guard = _guard()
    command = _fed(guard, 0.0, np.full(N, 1.0))
    guard.estop.on_message(True)
    safe = damping_torque(QD, DAMPING, LIMIT)
    # lockstep (watched=False): no timeout, but the e-stop holds
    np.testing.assert_allclose(guard.torque(10.0, INSIDE, QD, command, DT, watched=False), safe)
    guard.estop.on_message(False)
    np.testing.assert_allclose(guard.torque(10.1, INSIDE, QD, command, DT, watched=False), safe)
    assert guard.mode == 'estop'
    assert guard.estop.reset()[0]
    guard.torque(11.0, INSIDE, QD, command, DT, watched=False)         # the ramp begins
    np.testing.assert_allclose(guard.torque(11.2, INSIDE, QD, command, DT, watched=False), 1.0)


@pytest.mark.parametrize('q, tau, expected', [
    (UPPER + 0.75 * MARGIN, [4.0, -4.0, 4.0], [2.0, -4.0, 2.0]),   # outward halved, inward not
    (UPPER + 2.0 * MARGIN, [4.0, -4.0, 4.0], [0.0, -4.0, 0.0]),    # beyond the stop: none
    (LOWER - 0.625 * MARGIN, [-4.0, 4.0, -4.0], [-3.0, 4.0, -3.0]),
    (UPPER + 0.5 * MARGIN, [4.0, 4.0, 4.0], [4.0, 4.0, 4.0]),      # the fade starts here
    (UPPER + 1e-3, [4.0, 4.0, 4.0], [4.0, 4.0, 4.0]),              # a tracking error past
])                                                                  # the range: untouched
def test_outward_torque_fades_over_the_outer_half_of_the_margin(q, tau, expected):
    guard = _guard()
    _fed(guard, 0.0)
    np.testing.assert_allclose(guard.torque(0.0, q, QD, np.array(tau), DT), expected, atol=1e-12)
    assert guard.range_limited == (0 if expected == tau else 1)
    plain = _guard(range_guard=False)
    _fed(plain, 0.0)
    np.testing.assert_allclose(plain.torque(0.0, q, QD, np.array(tau), DT), tau)


def test_the_guard_of_the_plant_parameters_uses_their_stops_and_limits():
    p = load_config()['plant_simulator']
    guard = ActuatorGuard.from_params(p)
    np.testing.assert_array_equal(guard.effort_limit, p['effort_limit'])
    assert guard.margin == pytest.approx(math.radians(5.0))
    with pytest.raises(ValueError, match=r'margin must be > 0 rad \(margin: 0.0\)'):
        _guard_with_margin(0.0)


def _guard_with_margin(margin):
    return ActuatorGuard(LIMIT, DAMPING, 0.05, 0.2, LOWER, UPPER, margin)


def test_behind_a_controller_manager_a_held_command_with_a_still_liveness_times_out():
    # A JointGroupEffortController writes its last command at every cycle, for ever: the
    # guard is fed a fresh command each step and its watchdog never expires. Only the joint
    # controller's liveness, a count it changes, tells: held for command_timeout_s, the safe
    # torque, as for a command timeout; a NaN (a forward controller's "no command yet") is
    # no change; counting again ramps the commands back in.
    guard = _guard(liveness=True)
    command = np.array([4.0, -3.0, 1.0])
    t, count = 0.0, 0.0
    for _ in range(100):                    # 100 ms, counting every 10 ms
        t += DT
        _fed(guard, t, command)
        if round(t * 1e3) % 10 == 0:
            count += 1.0
        guard.on_liveness(count, t)
        np.testing.assert_array_equal(guard.torque(t, INSIDE, QD, command, DT), command)
    died = t                                # the controller dies; its count is held
    torques = []
    while t < died + 0.1:
        t += DT
        _fed(guard, t, command)             # the controller_manager's write, every cycle
        guard.on_liveness(count, t)
        guard.on_liveness(float('nan'), t)
        torques.append((t, guard.torque(t, INSIDE, QD, command, DT).copy(),
                        guard.timed_out(t)))
    safe = [when for when, tau, _ in torques
            if np.array_equal(tau, damping_torque(QD, DAMPING, LIMIT))]
    last_change = died - (died * 1e3 % 10) * 1e-3
    assert safe and safe[0] - last_change == pytest.approx(0.05, abs=1.5 * DT)
    assert all(out for when, _, out in torques if when >= safe[0])
    assert guard.safe_why == 'liveness timeout'
    assert guard.status(t).message == "the controller's liveness timed out (0.10 s)"
    values = guard.diagnostics(t)
    assert values['liveness_timeouts'] == 1 and values['command_timeouts'] == 0
    guard.on_liveness(count + 1, t)         # a restarted controller counts again
    t += DT
    _fed(guard, t, command)
    assert not guard.timed_out(t)
    tau, safe_tau = guard.torque(t, INSIDE, QD, command, DT), damping_torque(QD, DAMPING, LIMIT)
    assert guard.mode == 'running'          # and ramping in from the safe torque
    assert np.abs(tau - safe_tau).max() < 0.1 * np.abs(command - safe_tau).max()


def test_without_liveness_watched_the_liveness_changes_nothing():
    guard = _guard()
    command = _fed(guard, 0.0, np.array([1.0, 1.0, 1.0]))
    guard.on_liveness(1.0, 0.0)
    np.testing.assert_array_equal(guard.torque(0.01, INSIDE, QD, command, DT), command)
    assert 'liveness_age_ms' not in guard.diagnostics(0.01)


def test_a_liveness_received_before_a_stall_is_old_after_it():
    guard = _guard(liveness=True)
    guard.on_liveness(7.0, 1.0, received=0.9)       # received 100 ms ago, over the timeout
    _fed(guard, 1.0)
    assert guard.timed_out(1.0)

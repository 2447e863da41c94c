"""The supervisor (core/safety/supervisor.py): the watchdog, the e-stop latch, the safe
torque, the controller's Supervisor and the plant side's ramp."""
import numpy as np
import pytest

from exo_rmrctc.core.safety import supervisor


def test_watchdog_expires_after_its_timeout_and_counts_expirations():
    w = supervisor.Watchdog(0.05)
    assert w.expired(0.0)                # never fed
    w.feed(1.0)
    assert not w.expired(1.04)
    assert w.expired(1.0501)
    w.feed(2.0)
    assert not w.expired(2.01)
    assert w.expired(2.2) and w.expired(2.3)
    assert w.expirations == 2            # one per episode, not per check
    with pytest.raises(ValueError, match='timeout'):
        supervisor.Watchdog(0.0)


def test_estop_latches_until_released_and_reset():
    e = supervisor.EStop()
    e.on_message(True)
    e.on_message(False)                  # releasing the button does not clear it ...
    assert e.engaged
    e.on_message(True)
    done, why = e.reset()                # ... nor does a reset while it is asserted
    assert not done and 'asserted' in why and e.engaged
    e.on_message(False)
    assert e.reset()[0] and not e.engaged
    assert e.engagements == 1            # the second true came while engaged


def test_safe_torque_is_clipped_damping():
    tau = supervisor.damping_torque([1.0, -2.0, 100.0], [3.0, 3.0, 3.0], [50.0, 50.0, 50.0])
    np.testing.assert_allclose(tau, [-3.0, 6.0, -50.0])


def test_supervisor_goes_safe_and_ramps_back_with_the_integral_reset():
    resets = []
    sup = supervisor.Supervisor(np.full(7, 2.0), np.full(7, 100.0), 0.1,
                                reset=lambda: resets.append(1))
    qd = np.full(7, 0.5)
    control = np.full(7, 10.0)
    calls = []

    def ctrl():
        calls.append(1)
        return control

    def command(t, healthy=True, estop=False):
        return sup.command(t, healthy=healthy, estop=estop, qd=qd, control=ctrl)

    np.testing.assert_allclose(command(-1.0), 10.0)   # no ramp
    calls.clear()
    np.testing.assert_allclose(command(0.0, healthy=False), -1.0)
    assert sup.mode == 'safe' and not calls          # control is not even computed
    tau0 = command(1.0)                              # inputs back: reset, start the ramp
    assert sup.mode == 'running' and resets == [1]
    np.testing.assert_allclose(tau0, -1.0)           # no jump
    np.testing.assert_allclose(command(1.05), 4.5)
    np.testing.assert_allclose(command(1.2), 10.0)
    # the ramp is monotone between the two torques
    assert command(1.3, estop=True)[0] == -1.0 and sup.mode == 'estop'
    assert sup.safe_entries == 2      # the timeout, then the e-stop


def test_supervisor_can_start_safe_so_a_restarted_controller_ramps_in():
    sup = supervisor.Supervisor(np.ones(7), np.full(7, 100.0), 0.1, reset=lambda: None,
                                mode='safe')
    qd = np.ones(7)
    for t, expected in ((5.0, -1.0), (5.1, 9.0)):
        np.testing.assert_allclose(sup.command(t, healthy=True, estop=False, qd=qd,
                                               control=lambda: np.full(7, 9.0)), expected)
    with pytest.raises(ValueError, match='mode'):
        supervisor.Supervisor(np.ones(7), np.ones(7), 0.1, reset=lambda: None, mode='estop')


def test_plant_side_ramp_blends_returning_commands():
    ramp = supervisor.Ramp(0.2)
    assert ramp.blend(0.0, 5.0, -1.0) == 5.0          # nothing to ramp from
    ramp.restart(1.0)
    assert ramp.blend(1.0, 5.0, -1.0) == -1.0
    assert ramp.blend(1.1, 5.0, -1.0) == pytest.approx(2.0)
    assert ramp.blend(1.2001, 5.0, -1.0) == 5.0 and ramp.since is None

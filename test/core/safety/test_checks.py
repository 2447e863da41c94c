"""The safety logic (core/safety/checks.py) and the plant's end stops."""
import math

import numpy as np
import pytest

from exo_rmrctc.core.safety import checks
from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.model.friction import FrictionModel
from exo_rmrctc.core.model.kinematics import DEFAULT_EFFORT_LIMIT
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.plants.builtin import Plant

NAMES = list(JOINT_NAMES)
GOOD = (NAMES, np.zeros(7), np.zeros(7))


@pytest.mark.parametrize('names, q, qd, stamp, reason', [
    ([], [], [], 10, 'empty'),
    (NAMES[:6], np.zeros(6), np.zeros(6), 10, 'joint_names'),          # missing
    (NAMES[:6] + ['elbow'], np.zeros(7), np.zeros(7), 10, 'joint_names'),  # one replaced
    (NAMES[:6] + NAMES[:1], np.zeros(7), np.zeros(7), 10, 'joint_names'),  # repeated
    (NAMES, np.zeros(6), np.zeros(7), 10, 'wrong_length'),
    (NAMES, np.zeros(7), np.zeros(8), 10, 'wrong_length'),
    (['right_knee'] + NAMES, np.zeros(7), np.zeros(8), 10, 'wrong_length'),
    (NAMES, [0, 0, math.nan, 0, 0, 0, 0], np.zeros(7), 10, 'non_finite'),
    (NAMES, np.zeros(7), [0, 0, 0, math.inf, 0, 0, 0], 10, 'non_finite'),
    (NAMES, [0, 0, 0, 1e6, 0, 0, 0], np.zeros(7), 10, 'out_of_range'),
    (NAMES, np.zeros(7), np.full(7, 1e3), 10, 'out_of_range'),
    (NAMES, np.zeros(7), np.zeros(7), 5, 'stamp_backwards'),
    (NAMES, np.zeros(7), np.zeros(7), 6, 'stamp_backwards'),         # a repeat
    (NAMES, np.zeros(7), np.zeros(7), -100, 'stamp_backwards'),
])
def test_bad_states_are_rejected_with_their_reason(names, q, qd, stamp, reason):
    check = checks.StateCheck(NAMES, max_age_ns=1000)
    check.last_ns = 6
    assert check.check(stamp, names, q, qd, 10) == (reason, None, None)
    assert check.last_ns == 6                            # nothing accepted


def test_a_permuted_state_is_matched_by_name_and_old_ones_are_rejected():
    check = checks.StateCheck(NAMES, max_age_ns=1000)
    reason, q, _qd = check.check(100, NAMES[::-1], np.arange(7.0), np.zeros(7), 120)
    assert reason is None and check.last_ns == 100
    np.testing.assert_array_equal(q, np.arange(7.0)[::-1])
    assert q.flags.writeable
    assert check.check(200, *GOOD, 1201)[0] == 'stamp_too_old'
    assert check.check(200, None, *GOOD[1:], 10**12)[0] == 'stamp_too_old'
    assert checks.StateCheck(NAMES).check(200, *GOOD, 10**12)[0] is None   # no age limit


def test_a_superset_in_another_order_is_selected_by_name():
    # as joint_state_broadcaster publishes them: every joint of the robot, in its own order
    names = ['right_hip', *NAMES[3:], 'passive_toe', *NAMES[:3]]
    q = np.array([9.0, 3, 4, 5, 6, math.nan, 0, 1, 2])      # the others' values do not count
    qd = np.where(np.isnan(q), math.nan, -q)
    check = checks.StateCheck(NAMES)
    for stamp in (100, 200):                                 # the kept order, then reused
        reason, got_q, got_qd = check.check(stamp, names, q, qd, 0)
        assert reason is None
        np.testing.assert_array_equal(got_q, np.arange(7.0))
        np.testing.assert_array_equal(got_qd, -np.arange(7.0))
    assert checks.match_names(NAMES, names + NAMES[:1]) is None     # repeated
    assert check.check(300, names, np.where(np.isnan(q), 0, q), qd, 0)[0] is None
    q[1] = math.inf                                          # one of the expected joints
    assert check.check(400, names, q, qd, 0)[0] == 'non_finite'


def test_rejects_are_counted_per_reason():
    r = checks.Rejects()
    for reason in ('empty', 'non_finite', 'non_finite'):
        r.add(reason)
    assert r.summary('commands') == {'commands_rejected': 3, 'commands_rejected_empty': 1,
                                     'commands_rejected_non_finite': 2}


def test_watchdog_expires_after_its_timeout_and_counts_expirations():
    w = checks.Watchdog(0.05)
    assert w.expired(0.0)                # never fed
    w.feed(1.0)
    assert not w.expired(1.04)
    assert w.expired(1.0501)
    w.feed(2.0)
    assert not w.expired(2.01)
    assert w.expired(2.2) and w.expired(2.3)
    assert w.expirations == 2            # one per episode, not per check
    with pytest.raises(ValueError, match='timeout'):
        checks.Watchdog(0.0)


def test_estop_latches_until_released_and_reset():
    e = checks.EStop()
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
    tau = checks.damping_torque([1.0, -2.0, 100.0], [3.0, 3.0, 3.0], [50.0, 50.0, 50.0])
    np.testing.assert_allclose(tau, [-3.0, 6.0, -50.0])


def test_supervisor_goes_safe_and_ramps_back_with_the_integral_reset():
    resets = []
    sup = checks.Supervisor(np.full(7, 2.0), np.full(7, 100.0), 0.1,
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


@pytest.fixture(scope='module')
def plant():
    model = LowerLimbModel(Subject.paper())
    friction = FrictionModel.from_peak_torque(np.full(7, 5.0), 0.1)
    return Plant(model, friction, 1e-3, DEFAULT_EFFORT_LIMIT)


def test_end_stops_bound_a_runaway_command(plant):
    # Full torque on every joint for 3 s: without the stops the leg would spin; with them
    # every joint comes to rest within the stop's penetration of its end stop.
    lower, upper = position_limits()
    plant.reset(np.zeros(7))
    limit = np.asarray(DEFAULT_EFFORT_LIMIT)
    for _ in range(3000):
        plant.step(limit)
    beyond = plant.q - plant.stop_upper
    assert np.all(plant.q > upper)                       # it did reach the stops ...
    assert np.all(beyond < 0.1), np.degrees(beyond)      # ... and stayed in them
    assert np.abs(plant.qd).max() < 0.5
    assert np.all(np.isfinite(plant.q))
    plant.reset(np.zeros(7))
    for _ in range(3000):
        plant.step(-limit)
    assert np.all(plant.stop_lower - plant.q < 0.1)


def test_end_stops_do_nothing_inside_the_range(plant):
    model = plant.model
    free = Plant(model, plant.friction, 1e-3, DEFAULT_EFFORT_LIMIT, end_stops=False)
    for p in (plant, free):
        p.reset(np.radians([10, 30, 5, -40, 5, 10, 5]))
    for _ in range(200):
        for p in (plant, free):
            p.step(model.gravity(p.q) + 0.5)
    np.testing.assert_array_equal(plant.q, free.q)


def test_supervisor_can_start_safe_so_a_restarted_controller_ramps_in():
    sup = checks.Supervisor(np.ones(7), np.full(7, 100.0), 0.1, reset=lambda: None,
                            mode='safe')
    qd = np.ones(7)
    for t, expected in ((5.0, -1.0), (5.1, 9.0)):
        np.testing.assert_allclose(sup.command(t, healthy=True, estop=False, qd=qd,
                                               control=lambda: np.full(7, 9.0)), expected)
    with pytest.raises(ValueError, match='mode'):
        checks.Supervisor(np.ones(7), np.ones(7), 0.1, reset=lambda: None, mode='estop')


def test_plant_side_ramp_blends_returning_commands():
    ramp = checks.Ramp(0.2)
    assert ramp.blend(0.0, 5.0, -1.0) == 5.0          # nothing to ramp from
    ramp.restart(1.0)
    assert ramp.blend(1.0, 5.0, -1.0) == -1.0
    assert ramp.blend(1.1, 5.0, -1.0) == pytest.approx(2.0)
    assert ramp.blend(1.2001, 5.0, -1.0) == 5.0 and ramp.since is None

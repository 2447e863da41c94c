"""The input checks (core/safety/checks.py) and the plant's end stops."""
import math

import numpy as np
import pytest

from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.model.friction import FrictionModel
from exo_rmrctc.core.model.kinematics import DEFAULT_EFFORT_LIMIT
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.plants.builtin import Plant
from exo_rmrctc.core.safety import checks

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

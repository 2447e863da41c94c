"""The I^2 t guard (core/safety/thermal.py) with chosen times: the load's law, the warning, the
derate to the continuous torque and its release."""
import math

import numpy as np
import pytest

from exo_rmrctc.core.safety.actuator_guard import ActuatorGuard
from exo_rmrctc.core.safety.thermal import DERATED
from exo_rmrctc.core.safety.thermal import NORMAL
from exo_rmrctc.core.safety.thermal import ThermalGuard
from exo_rmrctc.core.safety.thermal import WARNING

PEAK = np.array([30.0, 30.0])
CONT = np.array([10.0, 10.0])
TAU_S = 2.0
DT = 0.001


def _guard():
    return ThermalGuard(CONT, PEAK, TAU_S, 0.8, PEAK.copy())


def test_a_constant_torque_follows_the_first_order_law():
    g = _guard()
    tau = np.array([10.0, 5.0])
    for _ in range(1000):                              # 1 s
        g.heat(tau, DT)
    expected = (tau / CONT) ** 2 * (1 - math.exp(-1.0 / TAU_S))
    np.testing.assert_allclose(g.load, expected, rtol=1e-9)


def test_the_peak_torque_derates_when_the_law_says_then_the_load_holds_at_the_rating():
    g = _guard()
    r2 = (PEAK[0] / CONT[0]) ** 2
    t_warn = TAU_S * math.log(r2 / (r2 - 0.8))
    t_derate = TAU_S * math.log(r2 / (r2 - 1.0))
    tau = np.array([30.0, 0.0])
    warned = derated = None
    for k in range(1, 3000):
        g.heat(np.minimum(tau, g.limit), DT)
        if warned is None and g.state[0] == WARNING:
            warned = k * DT
        if derated is None and g.state[0] == DERATED:
            derated = k * DT
    assert warned == pytest.approx(t_warn, abs=2 * DT)
    assert derated == pytest.approx(t_derate, abs=2 * DT)
    # derated: the limit is the continuous torque, so the load settles at the rating
    assert g.limit[0] == CONT[0] and g.limit[1] == PEAK[1]
    assert 1.0 - 1e-3 < g.load[0] <= 1.0 + 1e-2 and g.state[1] == NORMAL
    assert g.derates == 1


def test_the_derate_holds_until_the_load_is_back_under_the_warning():
    g = _guard()
    g.load[:] = [1.0, 0.0]
    g.heat(np.array([10.0, 0.0]), DT)
    assert g.state[0] == DERATED
    released = None
    for k in range(1, 5000):
        g.heat(np.zeros(2), DT)
        if g.state[0] != DERATED:
            released = k * DT
            break
    # from about 1 to 0.8 with no torque: TAU ln(1 / 0.8)
    assert released == pytest.approx(TAU_S * math.log(1.0 / 0.8), abs=0.01)
    assert g.limit[0] == PEAK[0]


def test_the_actuator_guard_clips_a_derated_joint_to_its_continuous_torque():
    guard = ActuatorGuard(PEAK, np.ones(2), 0.05, 0.2, lower=np.full(2, -1.0),
                          upper=np.full(2, 1.0), thermal=(CONT, TAU_S, 0.8),
                          names=['a', 'b'])
    q = qd = np.zeros(2)
    command = np.array([30.0, 3.0])
    applied = []
    for k in range(4000):
        guard.accept(command, None, k * DT)
        applied.append(guard.torque(k * DT, q, qd, command, DT).copy())
    applied = np.array(applied)
    assert applied[0, 0] == 30.0 and applied[-1, 0] == CONT[0]
    np.testing.assert_array_equal(applied[:, 1], 3.0)
    status = guard.status(4.0)
    assert status.level == 1 and 'derated' in status.message and 'a' in status.message
    assert guard.diagnostics(4.0)['thermal_derated_joints'] == 'a'


@pytest.mark.parametrize('kw, says', [
    (dict(continuous=[0.0, 1.0]), 'continuous_torque must be > 0'),
    (dict(time_constant_s=0.0), 'thermal_time_constant_s must be > 0'),
    (dict(warn_at=1.0), 'thermal_warn_at must be in (0, 1)'),
])
def test_bad_ratings_are_named(kw, says):
    args = dict(continuous=CONT, peak=PEAK, time_constant_s=TAU_S, warn_at=0.8,
                limit=PEAK.copy())
    args.update(kw)
    with pytest.raises(ValueError, match=says.replace('(', r'\(').replace(')', r'\)')):
        ThermalGuard(**args)

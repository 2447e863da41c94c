"""Joint SI quantities <-> a CiA 402 drive's integers (canopen/units.py): round trips,
quanta, direction and zero."""
import math

import pytest

from exo_rmrctc.canopen.units import INT16_MAX
from exo_rmrctc.canopen.units import JointUnits


@pytest.fixture(params=[(1, 0, 'increments_per_s'), (-1, 125000, 'increments_per_s'),
                        (1, -4000, 'rpm')])
def units(request):
    direction, zero, velocity_unit = request.param
    return JointUnits(100.0, 4096, 500, 0.07, direction, zero, velocity_unit)


def test_torque_round_trip_is_within_half_a_quantum(units, rng):
    quantum = units.joint_torque_per_mille
    assert quantum == pytest.approx(0.05)          # 0.5 N m rated x 100 / 1000
    for tau in rng.uniform(-150.0, 150.0, 200):
        back = units.per_mille_to_torque(units.torque_to_per_mille(tau))
        assert abs(back - tau) <= 0.5 * quantum + 1e-12


def test_the_direction_flips_the_drives_sign_not_the_joints(units):
    assert math.copysign(1, units.torque_to_per_mille(10.0)) == units.direction
    assert units.per_mille_to_torque(units.torque_to_per_mille(10.0)) == pytest.approx(10.0)


def test_torque_saturates_at_integer16(units):
    assert abs(units.torque_to_per_mille(1e9)) == INT16_MAX
    assert units.peak_torque == pytest.approx(INT16_MAX * 0.05)


def test_positions_round_trip_exactly_in_increments(units, rng):
    for increments in rng.integers(-2 ** 30, 2 ** 30, 200):
        q = units.increments_to_position(int(increments))
        assert units.position_to_increments(q) == increments
    assert units.increments_to_position(units.zero_offset) == 0.0


def test_a_motor_turn_is_a_ratio_th_of_a_joint_turn(units):
    turn = units.increments_to_position(units.zero_offset + 4096)
    assert abs(turn) == pytest.approx(2 * math.pi / 100.0)


def test_velocity_round_trip(units, rng):
    scale = units.value_to_velocity(1) * units.direction
    for qd in rng.uniform(-6.0, 6.0, 200):
        assert abs(units.value_to_velocity(units.velocity_to_value(qd)) - qd) <= 0.5 * scale


@pytest.mark.parametrize('field, value', [('gear_ratio', 0.0), ('increments_per_rev', 0),
                                          ('rated_torque_mnm', -5), ('torque_constant', math.nan),
                                          ('direction', 0), ('velocity_unit', 'deg_per_s')])
def test_bad_units_name_the_field(field, value):
    args = dict(gear_ratio=100.0, increments_per_rev=4096, rated_torque_mnm=500,
                torque_constant=0.07)
    args[field] = value
    with pytest.raises(ValueError, match=f'{field} must .*\\({field}: '):
        JointUnits(**args)

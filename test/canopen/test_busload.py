"""The bus load's arithmetic (canopen/busload.py) and its refusal."""
import pytest

from exo_rmrctc.canopen.busload import bus_load
from exo_rmrctc.canopen.busload import classic_frame_bits
from exo_rmrctc.canopen.busload import fd_frame_s

LEG = (('rpdo1', 4), ('tpdo1', 8), ('tpdo2', 4))


def test_classic_frames_worst_case():
    # Davis et al. 2007, eq. 1: 55 bits for a SYNC, 135 for 8 bytes
    assert [classic_frame_bits(s) for s in (0, 1, 4, 8)] == [55, 65, 95, 135]
    with pytest.raises(ValueError, match='size must be 0 to 8'):
        classic_frame_bits(9)


def test_seven_drives_at_1_khz_need_more_than_one_classic_bus():
    load = bus_load('leg', 1e6, 1000.0, 7, LEG, heartbeat_s=0.1)
    assert load.cycle_s == pytest.approx((55 + 7 * (95 + 135 + 95)) * 1e-6)     # 2330 us
    assert load.load > 2.3
    with pytest.raises(ValueError, match=r'bus leg: load must be <= 70 % \(load: 23[0-9.]+ %'):
        load.check(0.7)
    # the rate that fits is named, and fits
    fits = load.max_rate_hz(0.7)
    assert bus_load('leg', 1e6, fits, 7, LEG, heartbeat_s=0.1).load == pytest.approx(0.7)


def test_two_buses_at_500_hz_and_one_at_250_hz_fit_under_70_percent():
    four = bus_load('b', 1e6, 500.0, 4, LEG, heartbeat_s=0.1, master_heartbeat_s=0.1)
    assert 0.6 < four.load < 0.7
    one = bus_load('a', 1e6, 250.0, 7, LEG, heartbeat_s=0.1, master_heartbeat_s=0.1)
    assert 0.55 < one.load < 0.7
    four.check(0.7)
    one.check(0.7)


def test_can_fd_carries_one_12_byte_tpdo_at_1_khz_on_two_buses():
    tpdo = fd_frame_s(12, 1e6, 5e6)
    assert fd_frame_s(9, 1e6, 5e6) == tpdo                    # DLC rounds 9 up to 12 bytes
    assert 60e-6 < tpdo < 70e-6
    four = bus_load('fd', 1e6, 1000.0, 4, (('rpdo1', 4), ('tpdo1', 12)), heartbeat_s=0.1,
                    data_bitrate=5e6)
    assert 0.4 < four.load < 0.6
    seven = bus_load('fd', 1e6, 1000.0, 7, (('rpdo1', 4), ('tpdo1', 12)), heartbeat_s=0.1,
                     data_bitrate=5e6)
    assert seven.load > 0.7


def test_the_load_is_reported_for_the_diagnostics():
    values = bus_load('leg_a', 1e6, 500.0, 3, LEG, heartbeat_s=0.1).diagnostics()
    assert set(values) == {'bus_leg_a_load_pct', 'bus_leg_a_cycle_us', 'bus_leg_a_max_rate_hz'}
    assert values['bus_leg_a_cycle_us'] == pytest.approx(1030.0)

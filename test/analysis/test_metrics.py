"""The torque command's figures of merit on signals whose answers are known."""
import json

import numpy as np
import pytest

from exo_rmrctc.analysis.metrics import summary
from exo_rmrctc.analysis.metrics import TORQUE_KEYS
from exo_rmrctc.analysis.metrics import torque_quality
from exo_rmrctc.core.result import RunResult

NAMES = ('a', 'b')
DURATION = 3.0


def _run(tau_of_t, dt, meta_period=True, duration=DURATION):
    """A run of two joints whose torque command is tau_of_t(t), both the same."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    result = RunResult.allocate(t, NAMES, meta={'base_period_s': dt} if meta_period else {})
    result.tau_cmd[:] = tau_of_t(t)[:, None]
    result.q[:] = 0.0
    result.q_ref[:] = 0.0
    return result


def _square(t, amplitude, hz=200.0):
    # a phase off the samples, so that no sample falls on a zero crossing
    return amplitude * np.sign(np.sin(2 * np.pi * hz * t + 0.3))


PERIODS = pytest.mark.parametrize('dt, meta_period', [(1e-3, True), (5e-4, True),
                                                      (1e-3, False)])


@PERIODS
def test_a_ramp_steps_by_its_slope_and_has_nothing_above_the_band(dt, meta_period):
    slope = 7.0                                                        # N m/s
    q = torque_quality(_run(lambda t: slope * t - 3.0, dt, meta_period))
    np.testing.assert_allclose(q['max_torque_step_nm'], slope * dt, rtol=1e-9)
    np.testing.assert_allclose(q['p99_torque_step_nm'], slope * dt, rtol=1e-9)
    np.testing.assert_allclose(q['torque_hf_rms_nm'], 0.0, atol=1e-9)


@PERIODS
def test_a_slow_sine_has_little_above_the_band(dt, meta_period):
    amplitude, hz = 10.0, 1.0
    q = torque_quality(_run(lambda t: amplitude * np.sin(2 * np.pi * hz * t), dt,
                            meta_period))
    assert np.all(q['max_torque_step_nm'] <= 2 * np.pi * hz * amplitude * dt * 1.0001)
    assert np.all(q['torque_hf_rms_nm'] < 1e-3 * amplitude)


@PERIODS
def test_a_200_hz_square_wave_on_the_sine_is_above_the_band(dt, meta_period):
    amplitude, hz, a = 10.0, 1.0, 0.5
    q = torque_quality(_run(lambda t: amplitude * np.sin(2 * np.pi * hz * t) + _square(t, a),
                            dt, meta_period))
    # at 1 ms a 200 Hz period is 5 rows, three on one side and two on the other (a mean of
    # a / 5), and the 21-row window, four periods and a row, keeps 1/21 of each row
    np.testing.assert_allclose(q['torque_hf_rms_nm'], a, rtol=0.1)
    np.testing.assert_allclose(q['p99_torque_step_nm'], 2 * a, rtol=0.1)
    np.testing.assert_allclose(q['max_torque_step_nm'], 2 * a, rtol=0.1)


def test_the_start_transient_is_left_out():
    slope, jump = 7.0, 50.0
    run = _run(lambda t: slope * t + jump * (t >= 0.2), 1e-3)
    q = torque_quality(run)
    np.testing.assert_allclose(q['max_torque_step_nm'], slope * 1e-3, rtol=1e-9)
    np.testing.assert_allclose(q['torque_hf_rms_nm'], 0.0, atol=1e-9)
    # counted when the span starts before it
    q = torque_quality(run, after_s=0.1)
    np.testing.assert_allclose(q['max_torque_step_nm'], jump + slope * 1e-3, rtol=1e-9)
    assert np.all(q['torque_hf_rms_nm'] > 1.0)


def test_a_run_shorter_than_the_span_has_no_figures():
    q = torque_quality(_run(lambda t: t, 1e-3), after_s=DURATION + 1.0)
    for key in TORQUE_KEYS:
        assert np.all(np.isnan(q[key])), key


def test_a_window_under_two_periods_is_refused():
    with pytest.raises(ValueError, match=r'window_s must be >= two periods .*\(window_s: '
                                         r'0.001\)'):
        torque_quality(_run(lambda t: t, 1e-3), window_s=0.001)


def test_summary_carries_the_torque_figures():
    run = _run(lambda t: 2.0 * t + _square(t, 0.5), 1e-3)
    data = summary(run)
    q = torque_quality(run)
    for j, name in enumerate(NAMES):
        for key in TORQUE_KEYS:
            assert data['joints'][name][key] == pytest.approx(q[key][j])
    assert data['torque_quality'] == {'after_s': 0.5, 'moving_mean_s': 0.02, 'period_s': 1e-3}
    json.dumps(data)
    short = summary(_run(lambda t: t, 1e-3, duration=0.1))
    assert all(short['joints'][name][key] is None for name in NAMES for key in TORQUE_KEYS)

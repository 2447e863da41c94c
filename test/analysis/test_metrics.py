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


def _windows(result, sizes):
    """result's rows in consecutive RunResults of the given sizes (the last: the rest)."""
    from exo_rmrctc.core.result import FIELDS
    edges = np.cumsum([0] + list(sizes))
    edges = np.append(edges[edges < len(result.t)], len(result.t))
    for a, b in zip(edges[:-1], edges[1:]):
        yield RunResult(result.t[a:b], result.joint_names, meta=result.meta,
                        **{f: getattr(result, f)[a:b] for f in FIELDS})


@pytest.mark.parametrize('sizes', [[1] * 40 + [7] * 30, [600, 3, 17, 1000], [25] * 200])
@pytest.mark.parametrize('bounded', [False, True])
def test_a_run_taken_in_windows_has_the_figures_of_the_run_taken_whole(sizes, bounded):
    from exo_rmrctc.analysis.metrics import RunSummary
    rng = np.random.default_rng(len(sizes))
    run = _run(lambda t: 2.0 * t + _square(t, 0.5) + rng.normal(0, 0.1, t.size), 1e-3,
               meta_period=False)
    run.q[:] = rng.normal(0, 1e-3, run.q.shape)
    run.tau_cmd[rng.integers(0, len(run.t), 40), 1] = np.nan        # gaps in one joint
    run.tau_friction[:] = rng.normal(0, 1, run.q.shape)
    whole = summary(run)
    totals = RunSummary(NAMES, rows_at_most=len(run.t) + 5 if bounded else None)
    for part in _windows(run, sizes):
        totals.add(part)
    parts = totals.summary(run.meta)
    assert parts['samples'] == whole['samples'] and parts['duration_s'] == whole['duration_s']
    # (the period is the median step of the rows taken before the first figure)
    assert parts['torque_quality'] == pytest.approx(whole['torque_quality'], rel=1e-12)
    for name in NAMES:
        for key, value in whole['joints'][name].items():
            assert parts['joints'][name][key] == pytest.approx(value, rel=1e-12), (name, key)
    if bounded:       # the percentile kept only the largest steps, a few % of them
        kept = max(s.size for s in totals.quality.steps)
        assert kept <= 2 * (np.ceil(0.01 * (len(run.t) + 5)) + 2) + max(sizes)


def test_a_bound_under_the_runs_rows_is_an_error():
    from exo_rmrctc.analysis.metrics import TorqueQuality
    run = _run(lambda t: np.sin(t) * t, 1e-3)
    quality = TorqueQuality(1e-3, 2, rows_at_most=100)
    for part in _windows(run, [500] * 10):
        quality.add(part.t, part.tau_cmd)
    with pytest.raises(ValueError, match=r"rows_at_most must bound the run's rows"):
        quality.values()

"""The rates and the loop statistics in fixed-bin histograms (core/loops/timing.py)."""
import numpy as np
import pytest

from exo_rmrctc.core.loops.timing import Histogram
from exo_rmrctc.core.loops.timing import PeriodStats
from exo_rmrctc.core.loops.timing import Rates


def test_histogram_percentiles_bound_the_exact_ones_within_a_bin(rng):
    h = Histogram(resolution=1e-5, limit=0.05)
    x = np.concatenate([rng.gamma(20.0, 5e-5, 20000), [0.0, 0.12]])   # one beyond the limit
    for v in x:
        h.add(float(v))
    for q in (1, 50, 90, 99, 99.9):
        exact = np.percentile(x, q)
        assert exact - 1e-12 <= h.percentile(q) <= exact + 1e-5 + 1e-12, q
    assert h.max == pytest.approx(0.12)
    assert h.percentile(100) == pytest.approx(0.12)
    assert h.total / h.n == pytest.approx(np.mean(x))
    assert h.fraction_below(1e-3) == pytest.approx(np.mean(x < 1e-3), abs=1e-4)
    assert np.isnan(Histogram().percentile(50))


def test_period_stats_rate_lateness_and_overruns():
    s = PeriodStats(1e-3)
    t = 0.0
    for k in range(1000):
        deadline = k * 1e-3
        late = 0.8e-3 if k % 100 == 0 else 0.05e-3      # 10 cycles more than half late
        start = deadline + late
        s.record(start, deadline, start + (1.5e-3 if k == 500 else 0.2e-3))
        t = start
    out = s.summary()
    assert out['cycles'] == 1000
    assert out['rate_hz'] == pytest.approx(999 / (t - 0.8e-3), rel=1e-9)
    assert out['on_time_fraction'] == pytest.approx(0.99)
    assert out['overruns'] == 1
    assert out['period_max_ms'] == pytest.approx(1.75)
    assert out['period_p50_ms'] == pytest.approx(1.0, abs=0.011)   # within one 10 us bin


def test_rates_are_a_base_period_and_an_integer_ratio():
    with pytest.raises(ValueError, match='model_ratio'):
        Rates(0.001, 2.5)
    assert Rates(0.001, 10).model_period == pytest.approx(0.01)

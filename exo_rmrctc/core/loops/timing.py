"""Time in the loops: the rates (one base period and the model's ratio to it), the model's
tick grid, and loop statistics in fixed-bin histograms (periods, lateness, latencies, s).

Pure Python, numpy and numba, no clock of their own: the loops pass every time in, so the same
statistics serve the node graph and the plain tests of the runtime loops.
"""
import array
from dataclasses import dataclass
import math

import numpy as np

__all__ = ['Histogram', 'PeriodStats', 'ModelGrid', 'Rates']


class ModelGrid:
    """The reference model's ticks: every ratio-th base period of base_period_s, from t = 0
    (ns stamps on the messages' clock)."""

    def __init__(self, base_period_s, ratio):
        self.base_ns = int(round(base_period_s * 1e9))
        self.ratio = int(ratio)
        self.period_ns = self.base_ns * self.ratio

    def tick_of(self, stamp_ns):
        """The tick of the model period that holds the base step at stamp_ns (rounded to
        the base grid): the tick a lockstep state is answered with."""
        return (int(round(stamp_ns / self.base_ns)) // self.ratio) * self.period_ns

    def next_tick(self, stamp_ns):
        """The first tick at or after stamp_ns."""
        return -(-int(stamp_ns) // self.period_ns) * self.period_ns

    def is_tick(self, step):
        """Whether base step `step` is a tick."""
        return step % self.ratio == 0


class Histogram:
    """A duration's distribution (s) in fixed bins since the start: O(1) to add, and
    O(bins) to summarise: np.percentile over a minute of 1 kHz samples would sort sixty
    thousand values at each 1 Hz diagnostics, holding the GIL against the 1 kHz thread. The
    counts are a machine-integer array.array, not numpy: a 1 kHz loop adds to several
    histograms per cycle, and a numpy element update costs more than a Python one."""

    def __init__(self, resolution=1e-5, limit=0.2):
        self.resolution = resolution
        self.counts = array.array('q', bytes(8 * (int(round(limit / resolution)) + 1)))
        self.n = 0
        self.total = 0.0
        self.max = -math.inf

    def add(self, x):
        i = int(x / self.resolution) if x > 0.0 else 0
        self.counts[i if i < len(self.counts) else -1] += 1     # the last bin: beyond limit
        self.n += 1
        self.total += x
        if x > self.max:
            self.max = x

    def percentile(self, q):
        """The upper edge of the bin holding the q-th percentile (at most max): an upper
        bound, within one resolution of the exact value."""
        if self.n == 0:
            return math.nan
        k = int(np.searchsorted(np.cumsum(np.frombuffer(self.counts, dtype=np.int64)),
                                q / 100.0 * self.n))
        if k >= len(self.counts) - 1:
            return self.max              # the last bin: everything beyond the limit
        return min((k + 1) * self.resolution, self.max)

    def fraction_below(self, x):
        """Share of the values below x: exact when x is a multiple of the resolution."""
        if self.n == 0:
            return math.nan
        counts = np.frombuffer(self.counts, dtype=np.int64)
        return float(counts[:int(round(x / self.resolution))].sum()) / self.n


class PeriodStats:
    """Periods between cycle starts and lateness against the deadlines (s), since the start."""

    def __init__(self, period):
        self.period = period
        self.periods = Histogram()
        self.late = Histogram()
        self.count = 0
        self.overruns = 0      # cycles whose work ended after the next deadline
        self.skipped = 0       # deadlines dropped because the loop fell too far behind
        self._last = None

    def record(self, start, deadline, end):
        if self._last is not None:
            self.periods.add(start - self._last)
        self.late.add(start - deadline)
        self._last = start
        self.count += 1
        if end > deadline + self.period:
            self.overruns += 1

    def summary(self):
        p = self.periods
        if p.n < 1:
            return {'cycles': self.count}
        return {'cycles': self.count, 'rate_hz': p.n / p.total,
                'period_p50_ms': 1e3 * p.percentile(50),
                'period_p99_ms': 1e3 * p.percentile(99),
                'period_max_ms': 1e3 * p.max,
                'late_p99_ms': 1e3 * self.late.percentile(99),
                'on_time_fraction': self.late.fraction_below(0.5 * self.period),
                'overruns': self.overruns, 'skipped': self.skipped}


@dataclass(frozen=True)
class Rates:
    """One base period (s) and the model loop's integer ratio to it."""

    base_period: float = 0.001
    model_ratio: int = 10

    def __post_init__(self):
        if not (math.isfinite(self.base_period) and self.base_period > 0):
            raise ValueError(f'base_period must be > 0 (base_period: {self.base_period})')
        if isinstance(self.model_ratio, bool) or int(self.model_ratio) != self.model_ratio \
                or self.model_ratio < 1:
            raise ValueError(f'model_ratio must be an integer >= 1 '
                             f'(model_ratio: {self.model_ratio})')

    @property
    def model_period(self):
        return self.base_period * self.model_ratio

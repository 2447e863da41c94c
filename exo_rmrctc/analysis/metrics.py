"""Figures of merit of a RunResult: the summary.json of `simulate` and `report`."""
import json
import math

import numpy as np

__all__ = ['summary', 'RunSummary', 'write_summary', 'PAPER_MAX_ERROR_DEG', 'safe_torque_rows',
           'run_period', 'period_of', 'torque_quality', 'TorqueQuality', 'TORQUE_KEYS',
           'TORQUE_AFTER_S', 'TORQUE_WINDOW_S']

# Section 5 of the paper: max |tracking error| per joint (deg), RMRCTC, nominal subject.
PAPER_MAX_ERROR_DEG = {'sequential': (0.38, 0.68, 0.12, 0.29, 0.19, 0.17, 0.16),
                       'simultaneous': (0.38, 0.65, 0.22, 0.33, 0.13, 0.16, 0.17)}


# The torque figures leave out the start transient, and their band is above a moving mean of
# this width (torque_quality says why).
TORQUE_AFTER_S = 0.5
TORQUE_WINDOW_S = 0.02
TORQUE_KEYS = ('max_torque_step_nm', 'p99_torque_step_nm', 'torque_hf_rms_nm')


def run_period(result):
    """The run's base period (s): its meta's base_period_s, else the median step of its
    stamps (a recording of the graph)."""
    return period_of(result.meta, result.t)


def period_of(meta, t):
    """run_period of a run's meta and row times t (s)."""
    period = meta.get('base_period_s')
    if period:
        return float(period)
    if len(t) < 2:
        raise ValueError(f'a run must have two rows or a base_period_s to have a period '
                         f'(rows: {len(t)})')
    return float(np.median(np.diff(t)))


def torque_quality(result, after_s=TORQUE_AFTER_S, window_s=TORQUE_WINDOW_S):
    """How smooth the torque command is, per joint: what a person wearing the leg meets as
    noise, heat and buzz, and the tracking error hides (TorqueQuality says what each figure
    is). Returns {key of TORQUE_KEYS: (m,) ndarray, N m}."""
    quality = TorqueQuality(run_period(result), result.tau_cmd.shape[1], after_s, window_s)
    quality.add(result.t, result.tau_cmd)
    return quality.values()


class TorqueQuality:
    """The torque command's figures of merit, taken window by window of a run's rows (add)
    and the same as over all of them at once (values). Over the rows from `after_s` after
    the first on (the first 0.5 s by default are the start transient, left out as the
    errors' after-start figures leave it out):

    * max_torque_step_nm, p99_torque_step_nm : the largest and the 99th percentile of
      |tau_cmd[k] - tau_cmd[k-1]| over consecutive rows, one base period apart (after a gap
      in a recording, the change across it, which the actuator meets in one period after
      a held command);
    * torque_hf_rms_nm : the RMS of tau_cmd minus its centred moving mean over the 2h + 1
      rows within +-window_s / 2 (h = round(window_s / (2 period))), on the rows whose window
      lies inside the span (h rows trimmed at each end). A 20 ms mean passes the motion a
      person makes and the loops' tracking of it and leaves out what lies above about 20 Hz:
      its -3 dB point is 0.443 / window_s (22 Hz at 20 ms; 21 Hz for its 21 rows at 1 ms),
      so the deviation holds half the power of a 36 Hz component and, from 1 / window_s =
      50 Hz up, all of it within the mean's side lobes (x0.87 to x1.22).

    period : s, the run's (run_period); m : joints. rows_at_most : at least as many rows as
    the run has (None: unknown): the percentile then keeps only the largest 1 % of the
    steps (plus two) instead of all of them, which is all it needs, so that memory stays
    bounded. NaN for a joint without a finite step or a whole window in the span.
    """

    def __init__(self, period, m, after_s=TORQUE_AFTER_S, window_s=TORQUE_WINDOW_S,
                 rows_at_most=None):
        if not (math.isfinite(after_s) and after_s >= 0):
            raise ValueError(f'after_s must be >= 0 (after_s: {after_s})')
        if not (math.isfinite(window_s) and window_s >= 2 * period):
            raise ValueError(f'window_s must be >= two periods ({2 * period:g} s) '
                             f'(window_s: {window_s})')
        self.period, self.after_s = period, after_s
        self.h = int(round(window_s / (2 * period)))
        self.keep = None if rows_at_most is None else int(math.ceil(0.01 * rows_at_most)) + 2
        self.t_first = None
        self.rows = 0                                   # rows taken (after after_s)
        self.tail = np.empty((0, m))                    # the last 2h of them
        self.largest = np.full(m, np.nan)
        self.steps = [np.empty(0) for _ in range(m)]    # the finite steps (or the largest)
        self.counts = np.zeros(m, dtype=np.int64)       # finite steps per joint
        self.squares = np.zeros(m)                      # sums of squared deviations
        self.deviations = np.zeros(m, dtype=np.int64)

    def add(self, t, tau):
        """The next rows of the run: t (n,) s, tau (n, m) N m."""
        t = np.asarray(t, dtype=float)
        if not len(t):
            return
        if self.t_first is None:
            self.t_first = t[0]
        tau = tau[t - self.t_first >= self.after_s - 1e-6 * self.period]
        if not len(tau):
            return
        # the last 2h rows taken before (their windows reach into these), then these: the
        # centred means that now lie inside are those of the rows from the tail's h-th on,
        # the first whose window was not yet whole
        h = self.h
        ext = np.concatenate([self.tail, tau])
        steps = np.abs(np.diff(ext[max(len(self.tail) - 1, 0):], axis=0))
        if len(ext) > 2 * h:
            mean = np.lib.stride_tricks.sliding_window_view(ext, 2 * h + 1, axis=0)
            deviation = ext[h:len(ext) - h] - mean.mean(axis=-1)
        else:
            deviation = np.empty((0, ext.shape[1]))
        self.rows += len(tau)
        self.tail = ext[-2 * h:]
        for j in range(ext.shape[1]):
            s = steps[:, j][np.isfinite(steps[:, j])]
            if s.size:
                self.largest[j] = np.fmax(self.largest[j], s.max())
                self.counts[j] += s.size
                kept = np.concatenate([self.steps[j], s])
                if self.keep is not None and kept.size > 2 * self.keep:
                    kept = np.partition(kept, kept.size - self.keep)[kept.size - self.keep:]
                self.steps[j] = kept
            d = deviation[:, j][np.isfinite(deviation[:, j])]
            self.squares[j] += float(np.sum(d * d))
            self.deviations[j] += d.size

    def values(self):
        """{key of TORQUE_KEYS: (m,) ndarray, N m} over the rows taken so far."""
        m = len(self.counts)
        out = {key: np.full(m, np.nan) for key in TORQUE_KEYS}
        for j in range(m):
            if self.counts[j]:
                out['max_torque_step_nm'][j] = self.largest[j]
                out['p99_torque_step_nm'][j] = _percentile_99(self.steps[j], self.counts[j])
            if self.deviations[j]:
                out['torque_hf_rms_nm'][j] = math.sqrt(self.squares[j] / self.deviations[j])
        return out


def _percentile_99(largest, count):
    """np.percentile(s, 99) of `count` values s of which `largest` holds the largest (all
    of them, or at least the 1 % and two that the percentile's interpolation reads)."""
    if largest.size == count:
        return float(np.percentile(largest, 99))
    top = np.sort(largest)
    virtual = 0.99 * (count - 1)          # numpy's 'linear' method, its index and its lerp
    below = int(math.floor(virtual))
    first = count - top.size               # the rank of top[0]
    if below < first:
        raise ValueError(f"rows_at_most must bound the run's rows (steps: {count})")
    a, b = top[below - first], top[min(below + 1, count - 1) - first]
    gamma = virtual - below
    return float(b - (b - a) * (1 - gamma)) if gamma >= 0.5 else float(a + (b - a) * gamma)


def _finite_or_none(x):
    return float(x) if np.isfinite(x) else None


def summary(result):
    """Per joint (by name): max/RMS |error| (plant - reference, deg), peak torque command and
    peak plant friction (N m), and the torque command's steps and RMS above about 20 Hz after
    the start transient (N m, TorqueQuality; 'torque_quality' says over what); plus the run's
    scenario, controller and loop figures."""
    return RunSummary(result.joint_names).add(result).summary(result.meta)


class RunSummary:
    """summary() of a run taken window by window of its rows (add, e.g. io.run_reader's
    RunWindows), in memory that does not grow with the run (rows_at_most: TorqueQuality's)."""

    def __init__(self, joint_names, rows_at_most=None):
        self.names = list(joint_names)
        m = len(self.names)
        self.rows_at_most = rows_at_most
        self.rows, self.t_first, self.t_last = 0, None, None
        self.error_max = np.full(m, np.nan)
        self.error_squares = np.zeros(m)
        self.error_rows = np.zeros(m, dtype=np.int64)
        self.torque_peak = np.full(m, np.nan)
        self.friction_peak = np.full(m, np.nan)
        self.quality = None
        self.early = []                   # rows taken before the run's period was known
        self.period = None

    def add(self, part):
        """The next rows of the run (a RunResult on the run's time base); returns self."""
        if not len(part.t):
            return self
        if self.t_first is None:
            self.t_first = float(part.t[0])
        self.t_last = float(part.t[-1])
        self.rows += len(part.t)
        err = np.abs(np.degrees(part.error))
        self.error_max = np.fmax(self.error_max, _column_max(err))
        self.error_squares += np.where(np.isfinite(err), err * err, 0.0).sum(axis=0)
        self.error_rows += np.isfinite(err).sum(axis=0)
        self.torque_peak = np.fmax(self.torque_peak, _column_max(np.abs(part.tau_cmd)))
        self.friction_peak = np.fmax(self.friction_peak, _column_max(np.abs(part.tau_friction)))
        self.early.append((part.t, part.tau_cmd))
        if self.quality is None and self.rows >= 2:
            self.period = period_of(part.meta, np.concatenate([e[0] for e in self.early]))
            self.quality = TorqueQuality(self.period, len(self.names),
                                         rows_at_most=self.rows_at_most)
        if self.quality is not None:
            for t, tau in self.early:
                self.quality.add(t, tau)
            self.early = []
        return self

    def summary(self, meta):
        """The summary's dict, with the run's meta (its scenario, controller, recording)."""
        quality = self.quality.values() if self.quality is not None else None
        joints = {}
        for j, name in enumerate(self.names):
            n = int(self.error_rows[j])
            joints[name] = {
                'max_abs_error_deg': _finite_or_none(self.error_max[j]) if n else None,
                'rms_error_deg': math.sqrt(self.error_squares[j] / n) if n else None,
                'peak_torque_nm': _finite_or_none(self.torque_peak[j]),
                'peak_friction_nm': _finite_or_none(self.friction_peak[j]),
            }
            for key in TORQUE_KEYS:
                joints[name][key] = _finite_or_none(quality[key][j]) if quality else None
        kept = {k: v for k, v in meta.items() if (isinstance(v, (str, int, float, bool, list))
                or v is None) and k != 'recording'}
        return {'scenario': meta.get('scenario'), 'controller': meta.get('controller'),
                'plant_state': meta.get('plant_state'),
                'duration_s': self.t_last - self.t_first if self.rows else 0.0,
                'samples': self.rows, 'joints': joints,
                'torque_quality': {'after_s': TORQUE_AFTER_S, 'moving_mean_s': TORQUE_WINDOW_S,
                                   'period_s': self.period if quality else None},
                'meta': kept, 'recording': meta.get('recording', {}),
                'rows_without_fresh_reference': meta.get('rows_without_fresh_reference', 0)}


def _column_max(x):
    """Each column's largest finite value (NaN for a column with none)."""
    return np.fmax.reduce(np.where(np.isfinite(x), x, np.nan), axis=0)


def write_summary(data, path):
    """Write a summary (summary(), RunSummary.summary()) as summary.json at path."""
    with open(path, 'w') as f:
        json.dump(data, f, indent=2)


def safe_torque_rows(result, damping, effort_limit):
    """Per row k of a run (all but the last): whether the torque applied over [t_k, t_k+1]
    was the safe torque -D qd (core.safety.supervisor.damping_torque). The plant evaluates it
    with the velocity at the start of each of its steps, which the rows sample only once per
    period (and after a stall one row spans several steps), so a row matches within D times
    the range of the velocity over it and its two neighbours."""
    from exo_rmrctc.core.safety.supervisor import damping_torque
    damping = np.asarray(damping, dtype=float)
    qd = result.qd
    expected = damping_torque(qd[:-1], damping, effort_limit)
    padded = np.concatenate([qd[:1], qd, qd[-1:]])
    around = np.stack([padded[:-3], padded[1:-2], padded[2:-1], padded[3:]])   # k-1 .. k+2
    slack = damping * (around.max(axis=0) - around.min(axis=0)) + 1e-6
    return np.all(np.abs(result.tau_applied[:-1] - expected) <= slack, axis=1)

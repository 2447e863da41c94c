"""What a figure of a long run draws: every row up to a limit, then each series' minimum and
maximum over buckets of consecutive rows, so that a run of any length is drawn from bounded
memory and still shows its extremes (an error spike is never averaged away)."""
from dataclasses import dataclass

import numpy as np

from exo_rmrctc.core.result import FIELDS
from exo_rmrctc.core.result import RunResult

__all__ = ['Envelope', 'DrawnRun', 'BUCKETS']

# Buckets kept: a run of up to this many rows is drawn row by row; a longer one from 8192 to
# 16384 buckets, two rows each (a figure is some 900 pixels wide).
BUCKETS = 16384


@dataclass
class DrawnRun(RunResult):
    """A RunResult of the rows a figure draws (Envelope.drawn): the run's rows, or per bucket
    its minimum at the bucket's first time and its maximum at its last, per series and
    joint. derived : {name: rows} of the series computed from each window (Envelope's
    derived; the minimum of q - q_ref is not that of q less that of q_ref), error among
    them. pose_t, pose_q : (k,) s and (k, m) rad, each bucket's first row's time and
    position, the leg's poses a still can draw."""

    derived: dict = None
    pose_t: np.ndarray = None
    pose_q: np.ndarray = None

    @property
    def error(self):
        return self.derived['error']


class Envelope:
    """Take a run window by window (add: RunResults on the run's time base) and give the rows
    to draw (drawn). derived : {name: f(window) -> (n,) or (n, k) values}, series computed
    from each window besides its RunResult fields (the tracking error always is, as
    'error'); limit: the buckets kept (default BUCKETS)."""

    def __init__(self, joint_names, derived=None, limit=None):
        limit = BUCKETS if limit is None else limit
        if not limit >= 2:
            raise ValueError(f'limit must be >= 2 buckets (limit: {limit})')
        self.names = tuple(joint_names)
        self.derived = {'error': lambda part: part.error, **(derived or {})}
        self.limit = int(limit)
        self.width = 1                    # rows per bucket, doubled as the run grows
        self.t0, self.t1 = np.empty(0), np.empty(0)
        self.lo, self.hi = {}, {}         # {series: (buckets, k)}, from the first rows on
        self.pose = np.empty((0, len(self.names)))
        self.pending = None               # (t, {series: rows}) of a bucket not yet full

    def add(self, part):
        """The next rows of the run."""
        values = {f: getattr(part, f) for f in FIELDS}
        values.update({name: np.asarray(f(part), dtype=float).reshape(len(part.t), -1)
                       for name, f in self.derived.items()})
        t = np.asarray(part.t, dtype=float)
        if self.pending is not None:
            t = np.concatenate([self.pending[0], t])
            values = {s: np.concatenate([self.pending[1][s], v]) for s, v in values.items()}
            self.pending = None
        w = self.width
        full = (len(t) // w) * w
        if full < len(t):
            self.pending = (t[full:], {s: v[full:] for s, v in values.items()})
        if full:
            self._append(t[:full], {s: v[:full] for s, v in values.items()}, w)
        while len(self.t0) > self.limit:
            self._merge()

    def _append(self, t, values, w):
        k = len(t) // w
        self.t0 = np.concatenate([self.t0, t[::w]])
        self.t1 = np.concatenate([self.t1, t[w - 1::w]])
        for s, v in values.items():
            blocks = v.reshape(k, w, v.shape[1])
            self._extend(s, np.fmin.reduce(blocks, axis=1), np.fmax.reduce(blocks, axis=1))
        self.pose = np.concatenate([self.pose, values['q'][::w]])

    def _merge(self):
        """Halve the buckets: each pair becomes one (an odd last one stays as it is)."""
        even = len(self.t0) // 2 * 2

        def halve(x, pick):
            return np.concatenate([pick(x[:even:2], x[1:even:2]), x[even:]])

        self.t0 = halve(self.t0, lambda a, _b: a)
        self.t1 = halve(self.t1, lambda _a, b: b)
        self.pose = halve(self.pose, lambda a, _b: a)
        for s in self.lo:
            self.lo[s] = halve(self.lo[s], np.fmin)
            self.hi[s] = halve(self.hi[s], np.fmax)
        self.width *= 2

    def drawn(self, meta=None):
        """The DrawnRun of what was taken (a bucket not yet full ends it)."""
        if self.pending is not None:
            t, values = self.pending
            self.pending = None
            self._append_partial(t, values)
        meta = dict(meta or {})
        if self.width == 1:
            rows = dict(self.lo)
            t = self.t0
        else:
            t = np.stack([self.t0, self.t1], axis=1).ravel()
            rows = {s: np.stack([self.lo[s], self.hi[s]], axis=1).reshape(len(t), -1)
                    for s in self.lo}
        derived = {name: rows.pop(name) for name in self.derived}
        return DrawnRun(t, self.names, meta=meta, derived=derived, pose_t=self.t0.copy(),
                        pose_q=self.pose.copy(), **rows)

    def _extend(self, s, lo, hi):
        if s in self.lo:
            lo, hi = np.concatenate([self.lo[s], lo]), np.concatenate([self.hi[s], hi])
        self.lo[s], self.hi[s] = lo, hi

    def _append_partial(self, t, values):
        """A last bucket of fewer rows than the others."""
        self.t0 = np.append(self.t0, t[0])
        self.t1 = np.append(self.t1, t[-1])
        for s, v in values.items():
            self._extend(s, np.fmin.reduce(v, axis=0)[None], np.fmax.reduce(v, axis=0)[None])
        self.pose = np.concatenate([self.pose, values['q'][:1]])

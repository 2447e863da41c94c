"""Reference trajectories with exact derivatives: the test protocol of docs/results.md.

Every trajectory maps a time array t (n,) s to (q, qd, qdd), each (n, 7) in rad, rad/s,
rad/s^2, in joint coordinates q (see kinematics.anatomical_sign for the anatomical meaning).
"""
import csv
from dataclasses import dataclass
import math

import numpy as np

from exo_rmrctc.core.model.kinematics import anatomical_sign
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.model.kinematics import position_limits

__all__ = ['Trajectory', 'RaisedCosine', 'MinimumJerk', 'Spline', 'scenario', 'load_csv',
           'check_within_limits', 'PROTOCOL_AMPLITUDE_DEG', 'PROTOCOL_PERIOD_S', 'SCENARIOS']

# The protocol: joints 1..7 in the abduction / flexion / internal rotation / knee
# flexion / internal rotation / dorsiflexion / pronation direction.
PROTOCOL_AMPLITUDE_DEG = (30.0, 60.0, 30.0, 60.0, 20.0, 20.0, 20.0)
PROTOCOL_PERIOD_S = 4.0
SCENARIOS = ('sequential', 'simultaneous')


class Trajectory:
    """Base class: subclasses implement ``sample`` and set ``duration`` (s)."""

    duration = 0.0

    def sample(self, t):
        raise NotImplementedError

    def sample_at(self, t):
        """(q, qd, qdd), each (7,), at one time t (s)."""
        q, qd, qdd = self.sample(np.array([float(t)]))
        return q[0], qd[0], qdd[0]


@dataclass
class RaisedCosine(Trajectory):
    """q_i(t) = A_i / 2 (1 - cos(2 pi (t - t0_i) / T)) for t0_i <= t < t0_i + cycles_i T.

    amplitude : (7,) rad, signed in q; start : (7,) s; period : s; cycles : (7,) int.
    Outside its window each joint rests at 0.
    """

    amplitude: np.ndarray
    start: np.ndarray
    period: float
    cycles: np.ndarray

    def __post_init__(self):
        self.amplitude = np.asarray(self.amplitude, dtype=float)
        self.start = np.asarray(self.start, dtype=float)
        self.cycles = np.asarray(self.cycles, dtype=float)
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f'period must be > 0 (period: {self.period})')
        self.duration = float(np.max(self.start + self.cycles * self.period))

    def sample_at(self, t):
        """sample() at one time, with the same arithmetic in fewer array operations: the
        trajectory publisher calls it at every publish."""
        w = 2.0 * math.pi / self.period
        tau = float(t) - self.start
        wt = w * tau
        half = np.where((tau >= 0.0) & (tau < self.cycles * self.period),
                        0.5 * self.amplitude, 0.0)
        c = np.cos(wt)
        return half * (1.0 - c), half * w * np.sin(wt), half * w * w * c

    def sample(self, t):
        t = np.asarray(t, dtype=float)[:, None]
        w = 2.0 * math.pi / self.period
        tau = t - self.start
        # Half-open window: at the instants where the acceleration jumps, the sample carries
        # the value of the interval that follows, as a controller holding it should see.
        active = (tau >= 0.0) & (tau < self.cycles * self.period)
        half = 0.5 * self.amplitude
        q = np.where(active, half * (1.0 - np.cos(w * tau)), 0.0)
        qd = np.where(active, half * w * np.sin(w * tau), 0.0)
        qdd = np.where(active, half * w * w * np.cos(w * tau), 0.0)
        return q, qd, qdd


@dataclass
class MinimumJerk(Trajectory):
    """Point-to-point move from q0 to q1 (rad, (7,)) in `move_time` s, starting at `start` s."""

    q0: np.ndarray
    q1: np.ndarray
    move_time: float
    start: float = 0.0

    def __post_init__(self):
        self.q0 = np.asarray(self.q0, dtype=float)
        self.q1 = np.asarray(self.q1, dtype=float)
        if not (math.isfinite(self.move_time) and self.move_time > 0):
            raise ValueError(f'move_time must be > 0 (move_time: {self.move_time})')
        self.duration = self.start + self.move_time

    def sample(self, t):
        s = np.clip((np.asarray(t, dtype=float) - self.start) / self.move_time, 0.0, 1.0)
        s = s[:, None]
        inside = (s > 0.0) & (s < 1.0)
        d = self.q1 - self.q0
        p = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        dp = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / self.move_time
        ddp = (60 * s - 180 * s ** 2 + 120 * s ** 3) / self.move_time ** 2
        return self.q0 + d * p, np.where(inside, d * dp, 0.0), np.where(inside, d * ddp, 0.0)


class Spline(Trajectory):
    """Natural cubic spline through (t_k, q_k); C2, so accelerations are continuous.

    times : (n,) s, strictly increasing; positions : (n, 7) rad.
    Before the first and after the last knot the position is held, at rest.
    """

    def __init__(self, times, positions):
        t = np.asarray(times, dtype=float)
        y = np.asarray(positions, dtype=float)
        if t.ndim != 1 or t.size < 2 or y.shape != (t.size, N_JOINTS):
            raise ValueError(f'spline needs n >= 2 times and (n, 7) positions '
                             f'(times: {t.shape}, positions: {y.shape})')
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0))
            raise ValueError(f'spline times must increase strictly (time[{k + 1}]: {t[k + 1]})')
        self.t, self.y = t, y
        self.m = _natural_spline_second_derivatives(t, y)
        self.duration = float(t[-1])

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, self.t[0], self.t[-1])
        k = np.clip(np.searchsorted(self.t, tc, side='right') - 1, 0, self.t.size - 2)
        h = (self.t[k + 1] - self.t[k])[:, None]
        a = ((self.t[k + 1][:, None] - tc[:, None]) / h)
        b = 1.0 - a
        y0, y1, m0, m1 = self.y[k], self.y[k + 1], self.m[k], self.m[k + 1]
        q = a * y0 + b * y1 + ((a ** 3 - a) * m0 + (b ** 3 - b) * m1) * h * h / 6.0
        qd = (y1 - y0) / h + (-(3 * a * a - 1) * m0 + (3 * b * b - 1) * m1) * h / 6.0
        qdd = a * m0 + b * m1
        outside = ((t < self.t[0]) | (t > self.t[-1]))[:, None]
        return q, np.where(outside, 0.0, qd), np.where(outside, 0.0, qdd)


def _natural_spline_second_derivatives(t, y):
    n = t.size
    m = np.zeros_like(y)
    if n < 3:
        return m
    h = np.diff(t)
    # tridiagonal system for interior second derivatives (Thomas algorithm)
    diag = 2.0 * (h[:-1] + h[1:])
    rhs = 6.0 * ((y[2:] - y[1:-1]) / h[1:, None] - (y[1:-1] - y[:-2]) / h[:-1, None])
    sub = h[1:-1].copy()
    for i in range(1, n - 2):
        f = sub[i - 1] / diag[i - 1]
        diag[i] -= f * h[i]
        rhs[i] -= f * rhs[i - 1]
    x = np.zeros_like(rhs)
    x[-1] = rhs[-1] / diag[-1]
    for i in range(n - 4, -1, -1):
        x[i] = (rhs[i] - h[i + 1] * x[i + 1]) / diag[i]
    m[1:-1] = x
    return m


def scenario(name, amplitude_deg=PROTOCOL_AMPLITUDE_DEG, period=PROTOCOL_PERIOD_S, cycles=2):
    """The protocol's raised-cosine scenarios.

    'sequential': joints one after another, one cycle each (7 x period).
    'simultaneous': all joints together, `cycles` cycles.
    amplitude_deg are anatomical (positive = the named direction), converted to q here.
    """
    amp = np.radians(np.asarray(amplitude_deg, dtype=float)) * anatomical_sign()
    if amp.shape != (N_JOINTS,):
        raise ValueError(f'amplitude_deg must have 7 values (amplitude_deg: {amplitude_deg})')
    if name == 'sequential':
        traj = RaisedCosine(amp, np.arange(N_JOINTS) * period, period, np.ones(N_JOINTS))
    elif name == 'simultaneous':
        traj = RaisedCosine(amp, np.zeros(N_JOINTS), period, np.full(N_JOINTS, int(cycles)))
    else:
        raise ValueError(f'scenario must be one of {SCENARIOS} (scenario: {name!r})')
    check_within_limits(traj)
    return traj


def load_csv(path):
    """A trajectory from CSV: a header row, then time [s] and 7 joint positions [rad] per row.

    Optional further columns: 7 velocities, then 7 accelerations (with velocities). Without them
    the derivatives come from a natural cubic spline through the positions.
    """
    try:
        with open(path, newline='') as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError:
        raise ValueError(f'{path}: not a text file') from None
    numbered = [(i + 1, row) for i, row in enumerate(rows) if row]
    if len(numbered) < 3:
        raise ValueError(f'{path}: needs a header and at least 2 rows (rows: {len(numbered)})')
    if all(_is_number(v) for v in numbered[0][1]):
        raise ValueError(f'{path}: line 1 must be a header (time, 7 positions[, velocities'
                         f'[, accelerations]]), not numbers (line 1: {",".join(rows[0])})')
    width = len(numbered[1][1])
    if width not in (8, 15, 22):
        raise ValueError(f'{path}: expected 8, 15 or 22 columns (columns: {width})')
    values = []
    for line, row in numbered[1:]:
        if len(row) != width:
            raise ValueError(f'{path}: line {line} has {len(row)} columns, not {width}')
        try:
            values.append([float(v) for v in row])
        except ValueError:
            raise ValueError(f'{path}: non-numeric value on line {line}') from None
        if not all(math.isfinite(v) for v in values[-1]):
            raise ValueError(f'{path}: non-finite value on line {line}')
    data = np.array(values, dtype=float)
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0):
        line = numbered[1 + int(np.argmax(steps <= 0)) + 1][0]
        raise ValueError(f'{path}: time must increase from row to row (line {line}: '
                         f'{data[int(np.argmax(steps <= 0)) + 1, 0]:g} s)')
    spline = Spline(data[:, 0], data[:, 1:8])
    traj = spline if data.shape[1] == 8 else _Tabulated(spline, data)
    check_within_limits(traj)
    return traj


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


class _Tabulated(Trajectory):
    """Positions from the spline, velocities (and accelerations) interpolated from the file."""

    def __init__(self, spline, data):
        self.spline, self.data = spline, data
        self.duration = spline.duration

    def sample(self, t):
        q, qd, qdd = self.spline.sample(t)
        t = np.asarray(t, dtype=float)
        cols = [np.interp(t, self.data[:, 0], self.data[:, c]) for c in range(8, 15)]
        qd = np.stack(cols, axis=1)
        if self.data.shape[1] == 22:
            qdd = np.stack([np.interp(t, self.data[:, 0], self.data[:, c])
                            for c in range(15, 22)], axis=1)
        return q, qd, qdd


def check_within_limits(traj, dt=1e-3, lower=None, upper=None, tol=1e-9):
    """Raise ValueError naming the joint, the time and the value of the first excursion."""
    if lower is None or upper is None:
        lower, upper = position_limits()
    t = np.arange(0.0, traj.duration + 0.5 * dt, dt)
    q, _, _ = traj.sample(t)
    bad = (q < lower - tol) | (q > upper + tol)
    if np.any(bad):
        k, j = np.argwhere(bad)[0]
        raise ValueError(
            f'trajectory leaves the range of motion: joint {JOINT_NAMES[j]} at t = {t[k]:.3f} s '
            f'is {math.degrees(q[k, j]):.2f} deg, range [{math.degrees(lower[j]):.1f}, '
            f'{math.degrees(upper[j]):.1f}] deg')

"""What real hardware puts between the controller and the leg: a command that takes effect
some periods after the state it answers, and positions read by an absolute encoder with the
velocity estimated from them.

Both are small stateful objects stepped once per base period, used by the offline simulator
(and the encoder by the plant simulator node), so that offline runs meet the conditions a
controller meets on an exoskeleton.
"""
import math

from numba import njit
import numpy as np

from exo_rmrctc.core.discrete import velocity_cutoffs
from exo_rmrctc.core.discrete import velocity_gains
from exo_rmrctc.core.records import define

__all__ = ['Encoder', 'EncoderArgs', 'CommandDelay', 'delay_kernel',
           'measure_kernel']

EncoderArgs = define(globals(), 'EncoderArgs', (
    'resolution', 'estimate', 'alpha', 'dt', 'q_prev', 'v_prev'),
    'What measure_kernel takes of an Encoder: its resolution and velocity filter (estimate: '
    'whether velocities are estimated; alpha: the update gain per joint), and the previous '
    'reading and estimate, which it updates.')


@njit(cache=True)
def _new_encoder_args(*fields):
    """A EncoderArgs, built in compiled code: numba's cache keeps this constructor, where the
    record's own would compile again in every process."""
    return EncoderArgs(*fields)


class Encoder:
    """Absolute encoder of `bits` per revolution and a velocity estimate from its readings.

    bits : 0 reads the position exactly; else positions are rounded to 2 pi / 2^bits rad.
    velocity_filter_hz : Hz, one cutoff for every joint or one per joint. 0 takes the
        velocity exactly from the plant (a simulation idealisation); else the velocity is the
        backward difference of the read positions, (q_k - q_k-1) / dt, through a first-order
        low-pass of this cutoff, discretised exactly for a held input: v_k = v_k-1 + a
        (diff_k - v_k-1), a = 1 - exp(-2 pi f dt). A heavy joint takes a low cutoff (its
        torque multiplies the estimate's noise by its inertia), a light one a high cutoff
        (its loop needs the phase).
        The analysis of the sampled loops models the same filter (core/tuning/stability.py).
    dt : s, the period at which measure() is called.
    """

    def __init__(self, bits, velocity_filter_hz, dt):
        if bits < 0 or bits > 64:
            raise ValueError(f'bits must be 0 (exact) or 1..64 (bits: {bits})')
        self.resolution = 2.0 * math.pi / 2.0 ** bits if bits else 0.0     # rad
        self.cutoff_hz = velocity_cutoffs(velocity_filter_hz, np.size(velocity_filter_hz))
        self.dt = float(dt)
        self.estimates = bool(self.cutoff_hz.max() > 0.0)
        self.alpha = velocity_gains(self.cutoff_hz, self.dt)
        self._rate = None             # -2 pi f per joint, once the joint count is known
        self._q = None
        self._v = None
        self.args = None

    @property
    def exact(self):
        return self.resolution == 0.0 and not self.estimates

    def reset(self, q, qd):
        """Start from a pose (rad) and velocity (rad/s), as if read for a long time."""
        self._q = self.position(np.asarray(q, dtype=float))
        self._v = np.array(qd, dtype=float)
        self.alpha = self._gains(len(self._q), self.dt)
        self.args = _new_encoder_args(self.resolution, self.estimates, self.alpha,
                                      self.dt, self._q, self._v)

    def _gains(self, n, dt):
        """The filter's update gains over dt s for n joints (velocity_gains: 0 where the
        velocity is exact), from rates kept once: a late reading is the real-time plant's
        every cycle."""
        if self._rate is None or len(self._rate) != n:
            self._rate = -2.0 * np.pi * np.broadcast_to(self.cutoff_hz, (n,)).astype(float)
        return 1.0 - np.exp(self._rate * dt)

    def warm_up(self):
        """Load both compiled readings now (from numba's cache, or compiled without one:
        either takes longer than a period), not at the first state or the first late cycle."""
        n = len(self._q) if self._q is not None else self.cutoff_hz.size
        q, v = np.zeros(n), np.zeros(n)
        args = _new_encoder_args(self.resolution, self.estimates, self._gains(n, self.dt),
                                 self.dt, q.copy(), v.copy())
        measure_kernel(q, v, args, np.empty(n), np.empty(n))
        measure_over_kernel(q, v, args, 2.0 * self.dt, self._gains(n, 2.0 * self.dt),
                            np.empty(n), np.empty(n))

    def position(self, q):
        if self.resolution == 0.0:
            return np.array(q, dtype=float)
        return np.round(np.asarray(q) / self.resolution) * self.resolution

    def measure(self, q, qd, dt=None):
        """One period's reading of the plant's q (rad), qd (rad/s): (q read, qd estimated),
        fresh arrays. dt : s since the last reading, if not the period (an emulated drive
        whose host read it late or early: the estimate takes the time that passed)."""
        if self._q is None:
            self.reset(q, qd)
        q_read, v = np.empty(len(q)), np.empty(len(q))
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        if dt is None or dt == self.dt:
            measure_kernel(q, qd, self.args, q_read, v)
        else:
            measure_over_kernel(q, qd, self.args, dt, self._gains(len(q), dt), q_read, v)
        return q_read, v


@njit(cache=True)
def measure_kernel(q, qd, e, q_out, v_out):
    """Encoder.measure in one pass (a dozen numpy calls cost more than the plant's step), e
    its EncoderArgs; updates e.q_prev and e.v_prev in place."""
    measure_over_kernel(q, qd, e, e.dt, e.alpha, q_out, v_out)


@njit(cache=True)
def measure_over_kernel(q, qd, e, dt, alpha, q_out, v_out):
    """measure_kernel for a reading dt s after the last, with the filter's update gains alpha
    (one per joint) over that time."""
    resolution, estimate, q_prev, v_prev = e.resolution, e.estimate, e.q_prev, e.v_prev
    for j in range(q.shape[0]):
        read = np.round(q[j] / resolution) * resolution if resolution > 0.0 else q[j]
        if estimate:
            v_prev[j] += alpha[j] * ((read - q_prev[j]) / dt - v_prev[j])
            v_out[j] = v_prev[j]
        else:
            v_out[j] = qd[j]
        q_prev[j] = read
        q_out[j] = read


class CommandDelay:
    """Commands taking effect some base periods after the state they were computed from.

    delays : a fixed number of periods (int >= 0), or a sequence of per-command delays
        (periods, each >= 0) replayed in order and from the start again when it runs out.
    A command computed at step k from the state at t_k takes effect at step k + d_k and stays
    until a command computed later takes effect; one that is overtaken by a later command
    before it takes effect never acts (as when two arrive in one period). Before the first
    command takes effect the first command is held, as brakes hold the leg before start.
    """

    def __init__(self, delays):
        if np.ndim(delays) == 0:
            delays = [delays]
        delays = np.asarray(delays)
        if delays.size == 0 or not np.all(np.isfinite(delays)) or delays.min() < 0 \
                or np.any(delays != np.round(delays)):
            raise ValueError(f'delays must be integers >= 0 (delays: {delays[:8].tolist()})')
        self.delays = delays.astype(int)
        self.max_delay = int(self.delays.max())
        self.fixed = len(self.delays) == 1
        self.ring = None        # fixed delay: (max_delay + 1, n) commands, step k's at k % rows
        self.k = 0              # steps so far
        self._pending = []           # (effective step, computed step, command)
        self._current = None
        self._current_k = -1

    def warm_up(self, n):
        """Load the compiled kernel now, on scratch arrays (its first call loads it from
        numba's cache, or compiles it without one): not inside the first real period."""
        if self.fixed:
            delay_kernel(np.zeros((self.max_delay + 1, n)), 0, np.zeros(n), np.empty(n))

    def step(self, command):
        """The command computed now (N m, copied); returns the one that acts over this
        period."""
        if self.fixed:
            acting = np.empty(len(command))
            delay_kernel(self.ring_for(len(command)), self.k,
                         np.asarray(command, dtype=float), acting)
            self.k += 1
            return acting
        d = int(self.delays[self.k % len(self.delays)])
        self._pending.append((self.k + d, self.k, np.array(command, dtype=float)))
        if self._current is None:
            self._current = self._pending[0][2]
        keep = []
        for effective, computed, tau in self._pending:
            if effective <= self.k:
                if computed > self._current_k:
                    self._current, self._current_k = tau, computed
            elif computed > self._current_k:
                keep.append((effective, computed, tau))
        self._pending = keep
        self.k += 1
        return self._current

    def ring_for(self, n):
        """The fixed delay's ring of commands for n joints (allocated on first use), which
        delay_kernel steps in place: for compiled loops that delay without a Python call."""
        if not self.fixed:
            raise ValueError('only a fixed delay has a ring (delays: '
                             f'{self.delays[:8].tolist()})')
        if self.ring is None:
            self.ring = np.zeros((self.max_delay + 1, n))
        return self.ring


@njit(cache=True)
def delay_kernel(ring, k, command, acting):
    """CommandDelay.step for a fixed delay of ring.shape[0] - 1 periods at step k: stores
    the command and writes the one that acts into `acting` (the first command until the
    delay has passed)."""
    rows = ring.shape[0]
    ring[k % rows, :] = command
    oldest = k - (rows - 1)
    acting[:] = ring[(oldest if oldest >= 0 else 0) % rows]

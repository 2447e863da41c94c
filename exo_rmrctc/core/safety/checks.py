"""The input checks: what keeps a bad message from being used (docs/safety.md).

Every input is checked before a loop uses it, as plain numpy with the caller's clock: a joint
state's names, lengths, values and stamp (StateCheck), every array of the topic contract
against its bound (value_reason), each drop counted per reason (Rejects). The nodes use
them, and so can a real driver. What the leg gets when an input is missing or the e-stop is
pressed (the watchdogs, the e-stop latch, the safe torque, the ramp back) is supervisor.py.
"""
from numba import njit
import numpy as np

__all__ = ['REASONS', 'Rejects', 'match_names', 'StateCheck', 'value_reason', 'apart',
           'MAX_VELOCITY', 'MAX_POSITION', 'check_values', 'warm_up']

# Why an input was dropped: every reason has its own count in /diagnostics. no_model_tick:
# a lockstep state whose model tick never came (core.loops.schedule.GridTicks); no_mass: a model
# tick without the mass matrix (the layout of an older model node) for a controller that
# needs it.
REASONS = ('malformed', 'empty', 'wrong_length', 'joint_names', 'non_finite', 'out_of_range',
           'stamp_backwards', 'stamp_too_old', 'no_model_tick', 'no_mass')
MAX_VELOCITY = 50.0         # rad/s: beyond any human joint (about 20 rad/s at most)
MAX_POSITION = 2 * np.pi    # rad: beyond any range of motion, end stops included


class Rejects:
    """Counts of dropped inputs per reason."""

    def __init__(self):
        self.counts = dict.fromkeys(REASONS, 0)

    def add(self, reason):
        self.counts[reason] += 1

    @property
    def total(self):
        return sum(self.counts.values())

    def summary(self, prefix):
        out = {f'{prefix}_rejected': self.total}
        out.update({f'{prefix}_rejected_{k}': v for k, v in self.counts.items() if v})
        return out


def match_names(expected, names):
    """Index in `names` of every expected joint, or None when one is missing or a name is
    repeated. Other joints may be there, in any order: ros2_control's
    joint_state_broadcaster publishes every joint of the robot (the other leg, a passive
    joint), and the expected ones are selected by name."""
    names = list(names)
    if len(set(names)) != len(names):
        return None
    where = {name: i for i, name in enumerate(names)}
    if any(name not in where for name in expected):
        return None
    return [where[name] for name in expected]


@njit(cache=True)
def _values_code(x, start, bound):
    """0 when x is finite and x[start:] within +-bound, 1 if any is not finite, 2 if any is
    out of range (one pass: the 1 kHz path checks every input)."""
    code = 0
    for i in range(x.shape[0]):
        v = x[i]
        if not np.isfinite(v):
            return 1
        if i >= start and abs(v) > bound:
            code = 2
    return code


_CODES = (None, 'non_finite', 'out_of_range')


@njit(cache=True)
def apart(a, b, limit):
    """Whether |a - b| > limit on any element: the following-error check of every state,
    compiled (numpy's subtract, abs and max cost a dozen times as much at 1 kHz)."""
    for i in range(a.shape[0]):
        if abs(a[i] - b[i]) > limit:
            return True
    return False


def value_reason(x, start, bound):
    """None, 'non_finite' or 'out_of_range' for the values x (1-D float64): all finite, and
    x[start:] within +-bound. The one compiled pass every input of the 1 kHz path takes."""
    return _CODES[_values_code(x, start, bound)]


def warm_up():
    """Load the compiled check now, in both forms the inputs take: the read-only views of
    a message's bytes that the codecs decode, and writable arrays. From numba's cache each
    form costs a few ms at its first call, and without the cache (a fresh install) a compile
    of 50-250 ms: a loop must not pay that at its first input."""
    x = np.zeros(1)
    _values_code(x, 0, 1.0)
    apart(x, x, 1.0)
    x.flags.writeable = False
    _values_code(x, 0, 1.0)


def check_values(n, q, qd, stamp_ns, last_stamp_ns, now_ns, max_age_ns):
    """Reason or None for a joint state whose names are known to match: n positions and
    velocities, finite, within MAX_POSITION and MAX_VELOCITY, its stamp after last_stamp_ns
    (None: the first) and, with max_age_ns, no older than that at now_ns."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    if q.shape != (n,) or qd.shape != q.shape:
        return 'wrong_length'
    cq, cv = _values_code(q, 0, MAX_POSITION), _values_code(qd, 0, MAX_VELOCITY)
    if cq == 1 or cv == 1:
        return 'non_finite'
    if cq or cv:
        return 'out_of_range'
    if last_stamp_ns is not None and stamp_ns <= last_stamp_ns:
        return 'stamp_backwards'
    if max_age_ns and now_ns - stamp_ns > max_age_ns:
        return 'stamp_too_old'
    return None


class StateCheck:
    """The checks of a joint state before it is used: the expected joints selected by name
    (match_names: each once, others ignored), then check_values on them, with the stamp of
    the last state it accepted. The order of the last name list seen is kept: a publisher
    sends the same list every time.

    check(stamp_ns, names, q, qd, now_ns) -> (reason, None, None), or (None, q, qd) of the
    expected joints in the expected order as writable copies (the codecs decode read-only
    views of a message's bytes, a second array type for which the compiled kernels would
    load again). names None: the arrays are in the expected order already (the codec
    matched the names)."""

    def __init__(self, expected, max_age_ns=0):
        self.expected = list(expected)
        self.n = len(self.expected)
        self.max_age_ns = int(max_age_ns)
        self.last_ns = None          # the stamp of the last accepted state
        self._names = None
        self._order = None

    def check(self, stamp_ns, names, q, qd, now_ns):
        if names is not None:
            if names != self._names:
                order = match_names(self.expected, names)
                if order is None:
                    why = 'empty' if len(names) == 0 and len(q) == 0 else 'joint_names'
                    return why, None, None
                self._names, self._order = list(names), order
            if len(q) != len(names) or len(qd) != len(names):
                return 'wrong_length', None, None
            # the expected joints only: another joint's values are not this loop's concern
            # (a passive joint may well report NaN)
            q, qd = np.asarray(q, dtype=float)[self._order], \
                np.asarray(qd, dtype=float)[self._order]
        reason = check_values(self.n, q, qd, stamp_ns, self.last_ns, now_ns, self.max_age_ns)
        if reason is not None:
            return reason, None, None
        if names is None:
            q, qd = np.array(q, dtype=float), np.array(qd, dtype=float)
        self.last_ns = stamp_ns
        return None, q, qd

    def select(self, values, names):
        """Another field of the state check() just accepted (effort), for the expected joints
        in the expected order; None where it is empty or not one value per name (the
        message's names, or None when it was in the expected order)."""
        if values is None or len(values) != (self.n if names is None else len(names)):
            return None
        values = np.asarray(values, dtype=float)
        return values if names is None else values[self._order]

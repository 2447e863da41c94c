"""What keeps a fault from becoming a torque (docs/safety.md).

Input checks, watchdogs, the e-stop latch, the safe torque and the controller's resume ramp,
as plain numpy with the caller's clock: the nodes use them, and so can a real driver.

The safe torque is pure damping, ``tau = -D qd`` (clipped to the effort limits), on both the
controller and the plant / driver side. It is passive (it only removes energy), needs nothing
but a velocity, has no integrator to wind up and no set point that a stale or wrong state
could make it chase; the leg settles slowly under gravity, as with a braked exoskeleton's
short-circuited motors. Holding a position would need a trusted position and a gravity model
exactly when the inputs are not trusted.
"""
from numba import njit
import numpy as np

__all__ = ['REASONS', 'Rejects', 'match_names', 'StateCheck', 'value_reason', 'apart',
           'Watchdog', 'Heartbeat',
           'EStop', 'damping_torque', 'Supervisor', 'Ramp', 'MAX_VELOCITY', 'MAX_POSITION',
           'check_values', 'warm_up']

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


class Watchdog:
    """Expired when nothing was fed for longer than timeout (s), or never fed."""

    def __init__(self, timeout):
        if not timeout > 0:
            raise ValueError(f'watchdog timeout must be > 0 s (timeout: {timeout})')
        self.timeout = float(timeout)
        self.last = None
        self.expirations = 0
        self._expired = True

    def feed(self, t):
        self.last = t

    def expired(self, t):
        now = self.last is None or t - self.last > self.timeout
        if now and not self._expired:
            self.expirations += 1
        self._expired = now
        return now

    def age(self, t):
        return None if self.last is None else t - self.last


class Heartbeat:
    """The operator device's heartbeat, latched: lost when no true message came for timeout
    (s), or a false one came (a hold-to-run button let go), and then lost until reset() is
    called while it beats again. Before its first beat the leg waits for it (the safe
    torque, nothing latched): a graph started before its operator device runs once the device
    beats. timeout 0 switches it off (never lost): the default in simulation, where no
    operator device runs."""

    def __init__(self, timeout):
        if not timeout >= 0:
            raise ValueError(f'heartbeat_timeout_s must be >= 0 s (heartbeat_timeout_s: '
                             f'{timeout})')
        self.timeout = float(timeout)
        self.last = None              # s: the last true message
        self.released = False         # the last message was false
        self.latched = False
        self.losses = 0

    @property
    def watched(self):
        return self.timeout > 0

    def on_message(self, alive, t):
        """A heartbeat message (True: the operator is there) at time t (s)."""
        self.released = not alive
        if alive:
            self.last = t

    def beating(self, t):
        """Whether it beats at t: a true message within the timeout, none false since."""
        return self.last is not None and not self.released and t - self.last <= self.timeout

    def lost(self, t):
        """Whether the leg must hold the safe torque for the heartbeat at t (latches once it
        has beaten)."""
        if not self.watched:
            return False
        if self.last is None and not self.latched:
            return True               # waiting for the first beat
        if not self.latched and not self.beating(t):
            self.latched = True
            self.losses += 1
        return self.latched

    def reset(self, t):
        """(done, why): unlatch, if it beats again."""
        if not self.latched:
            return True, 'heartbeat was not lost'
        if not self.beating(t):
            return False, 'heartbeat not beating: start the operator device first'
        self.latched = False
        return True, 'heartbeat reset'

    def age(self, t):
        return None if self.last is None else t - self.last


class EStop:
    """Latched emergency stop. A true message engages it; it stays engaged until reset() is
    called while the last message received is false (the stop button released)."""

    def __init__(self):
        self.engaged = False
        self.asserted = False
        self.engagements = 0

    def on_message(self, value):
        self.asserted = bool(value)
        if self.asserted and not self.engaged:
            self.engaged = True
            self.engagements += 1

    def reset(self):
        """(done, why)."""
        if self.asserted:
            return False, 'e-stop still asserted: publish false on /exo/estop first'
        if not self.engaged:
            return True, 'e-stop was not engaged'
        self.engaged = False
        return True, 'e-stop reset'


def damping_torque(qd, damping, effort_limit):
    """The safe torque: -D qd, clipped to the effort limits (N m)."""
    return np.clip(-np.asarray(damping) * np.asarray(qd), -np.asarray(effort_limit),
                   np.asarray(effort_limit))


class Ramp:
    """The way back from the safe torque: after restart(t), commands blend in linearly over
    ramp_s from the safe torque (no step when inputs or a controller return). The plant /
    driver side uses it directly, the controller through its Supervisor."""

    def __init__(self, ramp_s):
        self.ramp_s = float(ramp_s)
        self.since = None

    def restart(self, t):
        self.since = t

    def blend(self, t, command, safe):
        if self.since is None or self.ramp_s <= 0:
            return command
        alpha = (t - self.since) / self.ramp_s
        if alpha >= 1.0:
            self.since = None
            return command
        return alpha * np.asarray(command) + (1.0 - alpha) * np.asarray(safe)


class Supervisor:
    """The joint controller's mode: 'running', 'safe' (an input timed out) or 'estop', with a
    ramp back from the safe torque to control when the inputs return.

    command(t, healthy=, estop=, qd=, control=): the torque to send at time t (s); `control`
    is called for the control torque and only when it is used; when control resumes the
    controller's integral is reset first (reset()) and the torque blends linearly from the
    safe torque to the control torque over ramp_s. It starts in `mode`: 'safe' for a
    controller that may start (or restart) next to a moving leg, so that its first commands
    ramp in; 'running' where the first step must be plain control (lockstep runs equal the
    offline simulator). safe_since is the time the current safe period began (-inf for one
    it started in: of unknown length).
    """

    def __init__(self, damping, effort_limit, ramp_s, reset, mode='running'):
        self.damping = np.asarray(damping, dtype=float)
        self.effort_limit = np.asarray(effort_limit, dtype=float)
        self.ramp = Ramp(ramp_s)
        self._reset = reset
        if mode not in ('running', 'safe'):
            raise ValueError(f"supervisor mode must be 'running' or 'safe' (mode: {mode!r})")
        self.mode = mode
        self.safe_entries = 0
        # when the current safe period began (s); one it starts in has lasted for ever
        self.safe_since = -np.inf

    def command(self, t, *, healthy, estop, qd, control=None):
        if estop or not healthy:
            if self.mode == 'running':
                self.safe_entries += 1
                self.safe_since = t
            self.mode = 'estop' if estop else 'safe'
            return damping_torque(qd, self.damping, self.effort_limit)
        if self.mode != 'running':
            self._reset()
            self.ramp.restart(t)
            self.mode = 'running'
        tau = control()
        if self.ramp.since is None:          # the 1 kHz common case: no safe torque to blend
            return tau
        return self.ramp.blend(t, tau, damping_torque(qd, self.damping, self.effort_limit))


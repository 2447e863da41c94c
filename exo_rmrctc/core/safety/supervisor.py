"""What keeps a fault from becoming a torque (docs/safety.md).

The watchdog, the operator heartbeat, the e-stop latch, the safe torque and the ramp back from
it, and the joint controller's Supervisor of them, as plain numpy with the caller's clock:
the nodes use them, and so can a real driver. The input checks before them are checks.py.

The safe torque is pure damping, ``tau = -D qd`` (clipped to the effort limits), on both the
controller and the plant / driver side. It is passive (it only removes energy), needs nothing
but a velocity, has no integrator to wind up and no set point that a stale or wrong state
could make it chase; the leg settles slowly under gravity, as with a braked exoskeleton's
short-circuited motors. Holding a position would need a trusted position and a gravity model
exactly when the inputs are not trusted.
"""
import numpy as np

__all__ = ['Watchdog', 'Liveness', 'Heartbeat', 'EStop', 'damping_torque', 'Ramp', 'Supervisor']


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

    def expire(self):
        """Count an expiry now, as expired() would, for a caller that knows its input is
        stale whatever was fed (its own process stalled)."""
        if not self._expired:
            self.expirations += 1
        self._expired = True


class Liveness:
    """A value that a live source changes, watched for its changes: alive while the value
    last changed within timeout (s), never before its first finite value.

    What ros2_control forwards is held: a controller_manager writes a forward controller's
    last value to its command interface at every cycle, and a JointState broadcaster
    republishes a hardware's last state with a fresh stamp, so a value's arrival proves
    nothing; only a change does. observe(value, t) takes one reading (a message's or a
    command interface's value, each cycle or as it comes) at t, s of the caller's clock;
    NaN, a forward controller's "no command yet" and its value after deactivation, changes
    nothing. A source that restarts its count still changes the value."""

    def __init__(self, timeout):
        self.watchdog = Watchdog(timeout)
        self.value = None
        self.changes = 0

    def observe(self, value, t):
        """A reading at t (s); True when it changed the value (the source is alive)."""
        value = float(value)
        if value != value or value == self.value:      # NaN, or held
            return False
        self.value = value
        self.changes += 1
        last = self.watchdog.last
        if last is None or t > last:
            self.watchdog.feed(t)
        return True

    def alive(self, t):
        return not self.watchdog.expired(t)

    def age(self, t):
        """s since the value last changed (None: never)."""
        return self.watchdog.age(t)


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

    def stop(self):
        """End the blend now: the caller blends from the torque applied instead (the joint
        controller's mode switch, core/control/modes.py)."""
        self.since = None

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


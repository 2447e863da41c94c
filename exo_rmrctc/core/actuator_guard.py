"""ActuatorGuard: the safety a driver owes the leg, between the commands it receives and the
actuators, apart from any physics.

The plant simulator's loop (core/plant_loop.py) runs one; a real driver node should run the
same (docs/hardware.md): ros2_control's JointGroupEffortController holds its last command for
ever when the commands stop, so without it a crashed joint controller leaves the leg driven.

It decides, from times passed in (s, a monotonic clock), with no ROS and no plant:
- which commands count: those the contract's codec accepted (checked elsewhere: length,
  finite, within the bound), counted per reason otherwise;
- the command watchdog: with no valid command for command_timeout_s, the damping safe torque
  -D qd (safety.damping_torque), until commands return, which then ramp in over
  resume_ramp_s;
- the latched e-stop (safety.EStop): the safe torque until reset while released;
- the effort limits: every torque clipped to effort_limit;
- range proximity: a commanded torque that pushes a joint further out fades linearly to zero over
  the outer half of the margin between its range of motion and its end stop
  (STOP_MARGIN_DEG beyond), so that no command drives a joint into its stop; torque back
  into the range is never reduced. The inner half is left free: references reach the edge
  of the range (the protocol's amplitudes are the ranges), and a working controller's
  tracking error (at most 0.16 deg over the grid of docs/results.md) must never meet the
  fade, or the graph would no longer equal the offline simulator, which has no driver.
"""
import math

from numba import njit
import numpy as np

from exo_rmrctc.core import safety
from exo_rmrctc.core.kinematics import position_limits
from exo_rmrctc.core.plant import STOP_MARGIN_DEG
from exo_rmrctc.core.records import define

__all__ = ['ActuatorGuard', 'GuardArgs', 'limit_kernel', 'FADE_FROM']

FADE_FROM = 0.5     # the fade starts this fraction of the margin beyond the range


GuardArgs = define(globals(), 'GuardArgs', (
    'effort_limit', 'lower', 'upper', 'width', 'range_guard', 'out'),
    'What limit_kernel takes of a guard: the effort limits, where the fades start (rad), their '
    'width to the stops (rad), whether they apply, and the output buffer.')


@njit(cache=True)
def _new_guard_args(*fields):
    """A GuardArgs, built in compiled code (see plant._new_plant_args)."""
    return GuardArgs(*fields)


@njit(cache=True)
def limit_kernel(g, q, tau):
    """g.out = tau clipped to +-g.effort_limit, and with g.range_guard its outward part faded
    linearly to 0 over g.width beyond [g.lower, g.upper]; returns whether the fade cut any
    joint. One compiled pass over one record: the driver's 1 kHz path takes it at every step,
    and a call with one record costs a third of one with its seven arrays apart."""
    cut = False
    out, limit, lower, upper, width = g.out, g.effort_limit, g.lower, g.upper, g.width
    for j in range(tau.shape[0]):
        t = min(max(tau[j], -limit[j]), limit[j])
        if g.range_guard:
            if t > 0.0 and q[j] > upper[j]:
                t *= max(0.0, 1.0 - (q[j] - upper[j]) / width)
                cut = True
            elif t < 0.0 and q[j] < lower[j]:
                t *= max(0.0, 1.0 - (lower[j] - q[j]) / width)
                cut = True
        out[j] = t
    return cut


class ActuatorGuard:
    """The driver-side safety of n actuators.

    effort_limit, safe_damping : (n,) N m, N m s/rad; command_timeout_s, resume_ramp_s : s;
    lower, upper : (n,) rad, the range of motion (default: the leg's); margin : rad from the
    range to the end stops (default STOP_MARGIN_DEG); range_guard : fade outward torque
    near the stops (False: only the effort limits).

    accept(command, reason, now) takes a command as the codec decoded it (None and a reason
    when it was rejected) at monotonic time now; torque(now, q, qd, command, watched=True)
    is the torque to apply: the command within the effort and range limits, or the safe
    torque when the e-stop is engaged or (watched) the watchdog has expired. Lockstep runs
    call it with watched=False: their time stands still without commands.
    """

    def __init__(self, effort_limit, safe_damping, command_timeout_s, resume_ramp_s,
                 lower=None, upper=None, margin=None, range_guard=True):
        self.effort_limit = np.asarray(effort_limit, dtype=float).copy()
        default_lower, default_upper = position_limits()
        self.lower = np.asarray(default_lower if lower is None else lower, dtype=float)
        self.upper = np.asarray(default_upper if upper is None else upper, dtype=float)
        self.margin = math.radians(STOP_MARGIN_DEG) if margin is None else float(margin)
        if not self.margin > 0:
            raise ValueError(f'margin must be > 0 rad (margin: {self.margin})')
        self.range_guard = bool(range_guard)
        # the limited command's buffer; where the fades start, and their width to the stops
        self._limited = np.empty(len(self.effort_limit))
        self.args = _new_guard_args(self.effort_limit, self.lower - FADE_FROM * self.margin,
                                    self.upper + FADE_FROM * self.margin,
                                    (1.0 - FADE_FROM) * self.margin, self.range_guard,
                                    self._limited)
        self.watchdog = safety.Watchdog(command_timeout_s)
        self.estop = safety.EStop()
        # Commands that flow before the start are used as they are, from the first step (a
        # ramp from the safe torque would let the leg sag under gravity while it lasts); with
        # none in time the first step is already the safe torque, and commands ramp in later.
        self.supervisor = safety.Supervisor(safe_damping, self.effort_limit, resume_ramp_s,
                                            lambda: None, mode='running')
        self.rejects = safety.Rejects()
        self._control = lambda: self._limited
        self.commands = 0
        self.range_limited = 0        # steps in which range proximity reduced a torque

    @classmethod
    def from_params(cls, p):
        """The guard of a plant_simulator (or driver) parameter section."""
        return cls(p['effort_limit'], p['safe_damping'], p['command_timeout_s'],
                   p['resume_ramp_s'], range_guard=p['range_guard'])

    @property
    def mode(self):
        """'running', 'safe' (commands timed out) or 'estop'."""
        return self.supervisor.mode

    def accept(self, command, reason, now):
        """A decoded command (N m) or the codec's reject reason; returns the reason or None.
        An accepted command feeds the watchdog."""
        if reason is not None:
            self.rejects.add(reason)
            return reason
        self.commands += 1
        self.watchdog.feed(now)
        return None

    def timed_out(self, now):
        """Whether the watchdog has expired at now (counts each expiry once)."""
        return self.watchdog.expired(now)

    def torque(self, now, q, qd, command, watched=True, timed_out=None):
        """The torque (n,) N m to apply at now for the state q, qd (rad, rad/s), valid until
        the next call (one buffer: the 1 kHz path allocates nothing). timed_out: the
        watchdog's verdict if already taken this cycle (None: take it now). The limits act
        on the command; the safe torque is passive damping, within the effort limits
        already, and is never faded: it must settle a leg that rests on a stop."""
        if watched and timed_out is None:
            timed_out = self.watchdog.expired(now)
        if limit_kernel(self.args, q, np.asarray(command, dtype=float)):
            self.range_limited += 1
        return self.supervisor.command(now, healthy=not (watched and timed_out),
                                       estop=self.estop.engaged, qd=qd, control=self._control)

    def warm_up(self):
        """Load the compiled limits now (see safety.warm_up), not at the first step."""
        n = len(self.effort_limit)
        limit_kernel(self.args, np.zeros(n), np.zeros(n))
        self._limited[:] = 0.0
        safety.warm_up()

    def diagnostics(self, now):
        """Its key/value pairs for the driver's /diagnostics status."""
        age = self.watchdog.age(now)
        return {'estop_engaged': self.estop.engaged,
                'estop_engagements': self.estop.engagements,
                'command_timeouts': self.watchdog.expirations,
                'safe_mode_entries': self.supervisor.safe_entries,
                'commands_received': self.commands,
                'rejected_messages': self.rejects.total, **self.rejects.summary('commands'),
                'command_age_ms': 'never' if age is None else 1e3 * age,
                'range_limited_steps': self.range_limited}

"""ActuatorGuard: the safety a driver owes the leg, between the commands it receives and the
actuators, apart from any physics.

The plant simulator's loop (core/loops/plant.py) runs one; a real driver node should run the
same (docs/hardware.md): ros2_control's JointGroupEffortController holds its last command for
ever when the commands stop, so without it a crashed joint controller leaves the leg driven.

It decides, from times passed in (s, a monotonic clock), with no ROS and no plant:
- which commands count: those the contract's codec accepted (checked elsewhere: length,
  finite, within the bound), counted per reason otherwise;
- the command watchdog: with no valid command for command_timeout_s, the damping safe torque
  -D qd (supervisor.damping_torque), until commands return, which then ramp in over
  resume_ramp_s. A command's age counts from when it was received (the caller passes the
  time its bus stamped on arrival), not from when the driver takes it: one that waited in
  a queue through a stall of the driver's process for longer than the timeout is stale,
  refused, and feeds nothing, so the stall is a command timeout like any other;
- the controller's liveness (supervisor.Liveness, on where the guard sits behind a
  controller_manager): a JointGroupEffortController writes its last command at every cycle
  for ever, so behind one the commands never stop and the watchdog above never expires when
  the joint controller dies. The joint controller's count of its commands (topics.LIVENESS)
  reaches the guard either as a topic or through the controller_manager (a
  ForwardCommandController into a GPIO command interface of the driver's,
  docs/hardware.md); with no change of that count for command_timeout_s, the safe torque,
  as for a command timeout;
- the latched e-stop (supervisor.EStop): the safe torque until reset while released;
- the operator heartbeat (supervisor.Heartbeat, off by default): once lost, the safe torque
  until it beats again and is reset;
- the effort limits: every torque clipped to effort_limit;
- the effort-time guard (core/safety/thermal.py): a motor whose I^2 t load nears its rating is
  warned of, then derated to its continuous torque;
- range proximity: a commanded torque that pushes a joint further out fades linearly to zero over
  the outer half of the margin between its range of motion and its end stop
  (STOP_MARGIN_DEG beyond), so that no command drives a joint into its stop; torque back
  into the range is never reduced. The inner half is left free: references reach the edge
  of the range (the protocol's amplitudes are the ranges), and a working controller's
  tracking error (the grid's target is at most analysis/grid.py's WHOLE_RUN_DEG anywhere,
  well inside the inner half; docs/results.md gives the worst case) must never meet the
  fade, or the graph would no longer equal the offline simulator, which has no driver.
"""
import math

from numba import njit
import numpy as np

from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.kinematics import STOP_MARGIN_DEG
from exo_rmrctc.core.records import define
from exo_rmrctc.core.safety import checks
from exo_rmrctc.core.safety import health
from exo_rmrctc.core.safety import supervisor
from exo_rmrctc.core.safety.thermal import DERATED
from exo_rmrctc.core.safety.thermal import ThermalGuard
from exo_rmrctc.core.safety.thermal import WARNING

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
    and a call with one record dispatches on one argument instead of its seven arrays apart
    (core/records.py)."""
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

    effort_limit, safe_damping : (n,) N m (the motors' peak torque), N m s/rad;
    command_timeout_s, resume_ramp_s : s; lower, upper : (n,) rad, the range of motion
    (default: the leg's); margin : rad from the range to the end stops (default
    STOP_MARGIN_DEG); range_guard : fade outward torque near the stops (False: only the
    effort limits); heartbeat_timeout_s : s, the operator heartbeat's (0: not watched);
    thermal : (continuous torque (n,) N m, time constant s, warn_at) of the I^2 t guard, or
    None for none; names : the joints' names, for its reports (default j0, j1, ...);
    liveness : watch the controller's liveness (on_liveness) with command_timeout_s.

    accept(command, reason, now, received=) takes a command as the codec decoded it (None and
    a reason when it was rejected) at monotonic time now, received at `received`; torque(now,
    q, qd, command, dt,
    watched=True) is the torque to apply for the next dt s: the command within the effort,
    thermal and range limits, or the safe torque when the e-stop is engaged, the guard is
    stopping, or (watched) the watchdog has expired or the heartbeat is lost. Lockstep runs
    call both with watched=False: their time stands still without commands, so none is late.
    """

    def __init__(self, effort_limit, safe_damping, command_timeout_s, resume_ramp_s,
                 lower=None, upper=None, margin=None, range_guard=True,
                 heartbeat_timeout_s=0.0, thermal=None, names=None, liveness=False):
        # the limits the kernels clip with: the peak torque, the continuous where derated
        self.effort_limit = np.asarray(effort_limit, dtype=float).copy()
        self.names = [f'j{j}' for j in range(len(self.effort_limit))] if names is None \
            else list(names)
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
        self.watchdog = supervisor.Watchdog(command_timeout_s)
        self.liveness = supervisor.Liveness(command_timeout_s) if liveness else None
        self.estop = supervisor.EStop()
        self.heartbeat = supervisor.Heartbeat(heartbeat_timeout_s)
        self.thermal = None if thermal is None else ThermalGuard(
            thermal[0], effort_limit, thermal[1], thermal[2], self.effort_limit)
        self.stopping = False         # the driver is going down: the safe torque to the end
        self.why_safe = ''            # why the last torque was the safe one
        self.recent = health.Recent()
        # Commands that flow before the start are used as they are, from the first step (a
        # ramp from the safe torque would let the leg sag under gravity while it lasts); with
        # none in time the first step is already the safe torque, and commands ramp in later.
        self.supervisor = supervisor.Supervisor(safe_damping, self.effort_limit,
                                                resume_ramp_s, lambda: None, mode='running')
        self.rejects = checks.Rejects()
        self._control = lambda: self._limited
        self.commands = 0
        self.stale = 0                # commands refused for their age at the taking
        self.range_limited = 0        # steps in which range proximity reduced a torque
        self._gap = None              # s: the largest command age timed out at since status()

    @classmethod
    def from_params(cls, p):
        """The guard of a plant_simulator (or driver) parameter section."""
        return cls(p['effort_limit'], p['safe_damping'], p['command_timeout_s'],
                   p['resume_ramp_s'], range_guard=p['range_guard'],
                   heartbeat_timeout_s=p['heartbeat_timeout_s'],
                   thermal=(p['continuous_torque'], p['thermal_time_constant_s'],
                            p['thermal_warn_at']), names=p['joints'],
                   liveness=p.get('behind_controller_manager', False))

    @property
    def mode(self):
        """'running', 'safe' (commands timed out) or 'estop'."""
        return self.supervisor.mode

    def accept(self, command, reason, now, received=None, watched=True):
        """A decoded command (N m), or None and the codec's reject reason, taken at now (s,
        monotonic) and received at `received` (s, the same clock: the time the driver's bus
        stamped on its arrival; None: now). Returns why it was refused, or None.

        An accepted command feeds the watchdog with its receive time, so its age counts from
        there. One received more than command_timeout_s before now is 'stale' (counted in
        `stale`, not a codec reject): it waited in a queue, in a stall of the driver's
        process, past the timeout, and must neither be applied nor feed the watchdog, which
        has then expired. watched=False (lockstep): never stale."""
        if reason is not None:
            self.rejects.add(reason)
            return reason
        received = now if received is None else received
        if watched and now - received > self.watchdog.timeout:
            self.stale += 1
            return 'stale'
        self.commands += 1
        last = self.watchdog.last
        if last is None or received > last:       # two inputs' queues: the newest counts
            self.watchdog.feed(received)
        return None

    def on_liveness(self, value, now, received=None):
        """A reading of the controller's liveness (its command count; NaN for none) at now,
        received at `received` (s, the same clock; None: now): a message's, or the value a
        hardware interface reads from its liveness command interface at each write(). Its
        age counts from the receipt, as a command's does. Ignored when not watched."""
        if self.liveness is not None:
            self.liveness.observe(value, now if received is None else received)

    def _liveness_lost(self, now):
        return self.liveness is not None and not self.liveness.alive(now)

    def timed_out(self, now, stalled_s=0.0):
        """Whether the watchdog has expired at now (counts each expiry once), or the caller's
        own loop did not run for stalled_s, longer than command_timeout_s: a command it took
        then reached its process after the stall, whatever its receive stamp says (the
        middleware's receiving thread stalled with it and stamps it after), so the stall is a
        command timeout like any other (counted as one)."""
        expired = self.watchdog.expired(now)
        if stalled_s > self.watchdog.timeout and not expired:
            self.watchdog.expire()
            return True
        return self._liveness_lost(now) or expired

    def on_heartbeat(self, alive, now):
        """An operator heartbeat message (True: alive) at monotonic time now."""
        self.heartbeat.on_message(alive, now)

    def reset(self, now):
        """The operator's reset of the latches (~/reset_estop): the e-stop, once released,
        and the heartbeat, once it beats again. (done, why)."""
        done, why = self.estop.reset()
        beat_done, beat_why = self.heartbeat.reset(now)
        if self.heartbeat.watched:
            return done and beat_done, f'{why}; {beat_why}'
        return done, why

    def stop(self):
        """The driver is going down (its launcher is gone): the safe torque from now on."""
        self.stopping = True

    def torque(self, now, q, qd, command, dt, watched=True, timed_out=None):
        """The torque (n,) N m to apply from now for dt s for the state q, qd (rad, rad/s),
        valid until the next call (one buffer: the 1 kHz path allocates nothing). timed_out:
        the watchdog's verdict if already taken this cycle (None: take it now). The limits
        act on the command; the safe torque is passive damping, within the effort limits
        already, and is never faded: it must settle a leg that rests on a stop. Whatever is
        applied heats the motors (the I^2 t guard)."""
        if watched and timed_out is None:
            timed_out = self.watchdog.expired(now) or self._liveness_lost(now)
        lost = watched and self.heartbeat.lost(now)
        if watched and timed_out and not self._liveness_lost(now):
            age = self.watchdog.age(now)
            if age is not None and (self._gap is None or age > self._gap):
                self._gap = age
        healthy = not (watched and timed_out) and not lost and not self.stopping
        if not healthy:
            self.why_safe = ('stopping' if self.stopping else 'heartbeat' if lost
                             else 'liveness timeout' if self._liveness_lost(now)
                             and not self.watchdog.expired(now) else 'command timeout')
        if limit_kernel(self.args, q, np.asarray(command, dtype=float)):
            self.range_limited += 1
        tau = self.supervisor.command(now, healthy=healthy, estop=self.estop.engaged, qd=qd,
                                      control=self._control)
        if self.thermal is not None:
            self.thermal.heat(tau, dt)
        return tau

    def warm_up(self):
        """Load the compiled limits now (see checks.warm_up), not at the first step."""
        n = len(self.effort_limit)
        limit_kernel(self.args, np.zeros(n), np.zeros(n))
        self._limited[:] = 0.0
        if self.thermal is not None:
            self.thermal.warm_up()
        checks.warm_up()

    @property
    def safe_why(self):
        """Why the actuators apply the safe torque ('' when they do not)."""
        mode = self.supervisor.mode
        return '' if mode == 'running' else 'e-stop' if mode == 'estop' else self.why_safe

    def status(self, now):
        """Its core.safety.health.Status (docs/safety.md, "Diagnostic levels", the plant's row)."""
        why = self.safe_why
        rejected = self.recent.since('rejects', self.rejects.total)
        statuses = [health.Status(health.OK, '')]
        if why == 'e-stop':
            statuses.append(health.Status(health.ERROR, 'e-stop latched'))
        elif why == 'stopping':
            statuses.append(health.Status(health.ERROR, 'stopping: the safe torque'))
        elif self.heartbeat.latched:
            statuses.append(health.Status(health.ERROR, 'operator heartbeat lost'))
        elif why == 'heartbeat':
            statuses.append(health.Status(health.STALE, 'waiting for the operator heartbeat'))
        elif self.commands == 0:
            statuses.append(health.Status(health.STALE, 'no command yet'))
        elif why == 'command timeout':
            statuses.append(health.input_status('commands', self.watchdog.age(now), True))
        elif why == 'liveness timeout':
            statuses.append(health.input_status("the controller's liveness",
                                                self.liveness.age(now), True))
        elif why:
            statuses.append(health.Status(health.WARN, f'safe torque ({why})'))
        # a gap that ended before this report (a stall of the driver's own process, whose
        # cycles and reports stop with it): still the commands' fault, by their age
        gap, self._gap = self._gap, None
        if gap is not None and why != 'command timeout':
            was = health.input_status('commands', gap, True)
            statuses.append(health.Status(was.level, f'{was.message} since the last report'))
        if rejected:
            statuses.append(health.Status(health.WARN, f'{rejected} commands rejected since '
                                          'the last report'))
        if self.thermal is not None:
            for state, what in ((DERATED, 'derated to the continuous torque'),
                                (WARNING, 'thermal load near the rating')):
                joints = self.thermal.joints(state)
                if joints:
                    statuses.append(health.Status(health.WARN, f'{what}: '
                                                  + ', '.join(self.names[j] for j in joints)))
        return health.worst(*statuses)

    def diagnostics(self, now):
        """Its key/value pairs for the driver's /diagnostics status."""
        age = self.watchdog.age(now)
        beat = self.heartbeat.age(now)
        live = None if self.liveness is None else self.liveness.age(now)
        thermal = {} if self.thermal is None else self.thermal.diagnostics(self.names)
        return {'estop_engaged': self.estop.engaged,
                'estop_engagements': self.estop.engagements,
                'command_timeouts': self.watchdog.expirations,
                'safe_mode_entries': self.supervisor.safe_entries,
                'commands_received': self.commands,
                'commands_stale': self.stale,
                'rejected_messages': self.rejects.total, **self.rejects.summary('commands'),
                'command_age_ms': 'never' if age is None else 1e3 * age,
                'range_limited_steps': self.range_limited,
                **({'liveness_age_ms': 'never' if live is None else 1e3 * live,
                    'liveness_changes': self.liveness.changes,
                    'liveness_timeouts': self.liveness.watchdog.expirations}
                   if self.liveness is not None else {}),
                **({'heartbeat_age_ms': 'never' if beat is None else 1e3 * beat,
                    'heartbeat_lost': self.heartbeat.latched,
                    'heartbeat_losses': self.heartbeat.losses}
                   if self.heartbeat.watched else {}),
                **thermal}

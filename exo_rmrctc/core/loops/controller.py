"""Loop 2 as the joint controller node runs it: one command per valid plant state.

The node decodes its inputs, hands them to ControllerLoop and publishes what the returned
Answer holds; the loop owns the input checks, the timing decisions (stale states, gaps, the
model tick each state is answered with), the safety supervisor, the model restart and the
following-error fault. Every time is passed in (ns stamps on the messages' clock), so the
tests drive it directly, and lockstep stays equal to the offline simulator.
"""
from collections import deque
from dataclasses import dataclass
from dataclasses import field

import numpy as np

from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.control.modes import MODES
from exo_rmrctc.core.control.modes import OperatingMode
from exo_rmrctc.core.control.reference import ModelSample
from exo_rmrctc.core.loops.restart import ModelRestart
from exo_rmrctc.core.loops.timing import PeriodStats
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.safety import checks
from exo_rmrctc.core.safety import health
from exo_rmrctc.core.safety import supervisor

__all__ = ['ControllerLoop', 'Answer', 'FOLLOWING_ERROR_HOLD_S', 'FOLLOWING_ERROR_LATCH_S']

# s: the safe period after a following-error fault when model restarts are off
# (model_restart_after_s 0); otherwise that one, so that the model restarts
FOLLOWING_ERROR_HOLD_S = 0.5
# s: a following-error fault this soon after the previous one's safe period ended latches the
# safe torque until ~/reset_estop. A single fault (a stall of the host) recovers through the
# model's restart; one that comes back while the restarted model leads the leg back
# (rejoin_s) or within a few of the loop's slowest oscillations after it means gains the
# loop cannot hold, and re-arming would only repeat the fault on the person's leg.
FOLLOWING_ERROR_LATCH_S = 5.0
# A state's effort is one of this loop's commands (applied by the plant) when it is within
# APPLIED_RTOL of it plus APPLIED_ATOL_NM on every joint, for one of the commands of the last
# APPLIED_WITHIN_PERIODS periods (the command delay and the host's own); a plant's safe
# torque, a damping law, differs from the commands that hold a leg by far more
APPLIED_RTOL = 0.1
APPLIED_ATOL_NM = 2.0
APPLIED_WITHIN_PERIODS = 10
_MODEL_FIELDS = ('position', 'velocity', 'acceleration', 'effort')


@dataclass
class Answer:
    """What one input made happen. commands: (stamp_ns of the state each answers, (n,) N m),
    in order; reject: why the input was dropped; restart: a model restart to publish before
    the commands, (stamp_ns, q, qd, repeat); faults: following-error faults; dropped:
    waiting states dropped, their step's model tick never having come."""

    commands: list = field(default_factory=list)
    reject: str = None
    restart: tuple = None
    faults: int = 0
    dropped: int = 0


class ControllerLoop:
    """Loop 2: the controller's fast loop (Eq 54's PID by default), once per valid plant state.

    p : the joint_controller parameters (core.params), whose controller names the control
    law (core.control.laws); setup : the core.run_setup.Setup of the configuration (the
    model's friction for tau_f, the model for CTC); schedule : core.loops.schedule.Schedule. Which
    model tick answers a state is the schedule's (Schedule.ticks: in real time the newest,
    in lockstep the tick of the state's own step).

    Leaving a safe period of model_restart_after_s or longer with the leg away from the
    model, the loop restarts the model from the measured pose (restart.ModelRestart) before
    control resumes. A joint further than max_following_error_deg from the model, while the
    PID drives the leg, is a following-error fault: on a host too slow for the loop, the
    delays can outgrow what the gains tolerate, and the loop then oscillates ever wider. That
    state's command is already the safe torque, which then holds for model_restart_after_s
    (FOLLOWING_ERROR_HOLD_S if that is 0); control resumes as after any long safe period,
    from a restarted model. A second fault within FOLLOWING_ERROR_LATCH_S of the end of the
    first one's safe period latches the safe torque until reset() (~/reset_estop, with the
    e-stop's latch), unless the states' effort shows that the plant was not applying this
    loop's commands (its own safe torque held the leg: the faults are its symptom).

    A gap in the states longer than state_timeout_s (real time) is a safe period: the state
    after it gets the safe torque and, while tracking with the leg away from the model, the
    model restarts from the measured pose, as after any long safe period. With
    driver_liveness (real time), a state while the driver's count of measurements
    (on_driver_liveness) has not changed for state_timeout_s is stale whatever its stamp (a
    joint_state_broadcaster stamps its update time): it is answered with the safe torque. The
    count comes at the model rate (every 10 ms), so max_state_age_s (20 ms) would take one
    count a host's hiccup delayed for a frozen driver; state_timeout_s is what a gap in the
    states themselves is given.

    The operating mode (core/control/modes.py: track, hold, gravity_compensation, zero_torque) is
    asked for with request_mode(name) from any thread, and taken at the next state, blended
    from the loop's last command. Returning to track with the leg away from the model
    restarts the model from the measured pose; the mode that held the leg goes on holding it
    until the restarted model's first tick, and track then blends in from the torque applied.
    The following-error check applies while tracking only.
    """

    def __init__(self, p, setup, schedule):
        self.names = list(p['joints'])
        self.n = len(self.names)
        self.schedule = schedule
        self.states = checks.StateCheck(self.names,
                                        schedule.max_state_age_ns(p['max_state_age_s']))
        self.gap_timeout = schedule.timeout(p['state_timeout_s'])
        self.driver = (supervisor.Liveness(self.gap_timeout)
                       if p['driver_liveness'] and self.gap_timeout else None)
        self.frozen = False           # the newest state's driver had stopped measuring
        self.frozen_states = 0
        self.model_timeout = p['model_timeout_s']
        self.law = by_name(p['controller'])
        self.controller = self.law.joint_controller(p, setup.friction, setup.model)
        # load the compiled kernels now, not inside the first real period
        zero = np.zeros(self.n)
        self.controller.step(0.0, ModelSample(0.0, zero, zero, zero, zero,
                                              mass=np.eye(self.n)), zero, zero)
        self.controller.reset()
        checks.warm_up()
        self.estop = supervisor.EStop()
        self.supervisor = supervisor.Supervisor(p['safe_damping'], p['effort_limit'],
                                                p['resume_ramp_s'], self.controller.reset,
                                                mode=schedule.controller_start)
        self.rejects = {'joint_states': checks.Rejects(), 'model_state': checks.Rejects()}
        self.stats = PeriodStats(p['base_period_s'])      # periods between answered states
        self.ticks = schedule.ticks()
        self.commands = 0
        self.lower, self.upper = position_limits()
        self.restart = ModelRestart(p['model_restart_after_s'], self.lower, self.upper)
        self.max_error = np.radians(p['max_following_error_deg'])
        self.fault_hold = p['model_restart_after_s'] or FOLLOWING_ERROR_HOLD_S
        self.fault_until = -np.inf    # s: the safe torque holds until then after a fault
        self.following_faults = 0
        self.fault_latched = False    # until reset(): FOLLOWING_ERROR_LATCH_S
        # the commands of the last periods, one of which the plant applies, and whether the
        # newest state's effort says it did (None: not known)
        self.recent_commands = deque(maxlen=APPLIED_WITHIN_PERIODS)
        self.applying = None
        self.modes = OperatingMode(setup.model, p['kp'], p['kv'], p['effort_limit'],
                                   p['resume_ramp_s'], self.controller.reset)
        self._asked_mode = None       # a mode asked for, taken at the next state
        self._track_after_restart = False  # track was asked for: taken once the model restarts
        self.last_command = None      # (n,) N m: the loop's last command, a switch blends from
        self._gap_s = None            # s: the gap in the states that began the safe period
        self._gap_restart = False     # a gap came: restart the model at its state's command
        self.recent = health.Recent()

    @property
    def sample(self):
        """The newest model tick, or None."""
        return self.ticks.newest

    @property
    def mode(self):
        if self.sample is None:
            return 'waiting for the model'
        return self.supervisor.mode

    def request_mode(self, name):
        """Ask for operating mode `name` (taken at the next state); (accepted, why)."""
        if name not in MODES:
            return False, f'mode must be one of {", ".join(MODES)} (mode: {name!r})'
        if name == 'hold' and self.states.last_ns is None:
            return False, 'no joint state yet: nothing to hold'
        self._asked_mode = name
        return True, f'switching to {name}'

    def reset(self):
        """~/reset_estop: the latched e-stop and the latched following-error fault, once the
        e-stop is released; (done, why)."""
        done, why = self.estop.reset()
        if done and self.fault_latched:
            self.fault_latched = False
            why = f'{why}; following-error fault latch reset'
        return done, why

    def reject(self, topic, reason):
        """Count a dropped input (e.g. 'malformed': it did not decode)."""
        self.rejects[topic].add(reason)
        return Answer(reject=reason)

    def on_model(self, tick, reason=None):
        """A /exo/model_state tick as the contract's codec decodes it: its time t (s) and
        the blocks position, velocity, acceleration, effort (tau_M) and mass (M_hat), or the
        reason it was rejected; a tick without mass ('no_mass': an older layout) is rejected
        where the controller needs it. Answers the states that waited for it."""
        newest = self.sample
        if reason is None and newest is not None and tick.t <= newest.t:
            reason = 'stamp_backwards'
        if reason is not None:
            return self.reject('model_state', reason)
        if self.controller.needs_mass and 'mass' not in tick:
            return self.reject('model_state', 'no_mass')
        # writable copies: see checks.StateCheck
        sample = ModelSample(tick.t, *(np.array(tick[name], dtype=float)
                                       for name in _MODEL_FIELDS),
                             mass=np.array(tick['mass'], dtype=float) if 'mass' in tick
                             else None)
        self.ticks.add_tick(sample, int(round(tick.t * 1e9)))
        return self._answer(Answer())

    def on_driver_liveness(self, count, now_ns):
        """The driver's count of its measurements, received at now_ns (this node's clock)."""
        if self.driver is not None:
            self.driver.observe(count, now_ns * 1e-9)

    def on_state(self, stamp_ns, names, q, qd, now_ns, effort=None):
        """A /joint_states message. names : None when the message is in joint order (the
        codec checked its names), else the names it carries; now_ns : this node's clock (for
        the state's age, where the schedule limits it); effort : (n,) N m, the torque the
        plant applied over the period that ended at the stamp, in joint order, where the
        message carries it (None or empty: not known)."""
        last_ns = self.states.last_ns
        reason, q, qd = self.states.check(stamp_ns, names, q, qd, now_ns)
        if reason is not None:
            return self.reject('joint_states', reason)
        self.applying = self._applies_ours(self.states.select(effort, names))
        self.frozen = self.driver is not None and not self.driver.alive(now_ns * 1e-9)
        self.frozen_states += self.frozen
        if (self.gap_timeout is not None and last_ns is not None
                and (stamp_ns - last_ns) * 1e-9 > self.gap_timeout):
            # states stopped for a while: the safe torque for this one, then the model's
            # restart where the leg is (the model went on meanwhile) or the ramp back
            self.supervisor.command(stamp_ns * 1e-9, healthy=False,
                                    estop=self.estop.engaged, qd=qd)
            self._gap_s = (stamp_ns - last_ns) * 1e-9
            self._gap_restart = True
        out = Answer(dropped=self.ticks.add_state((stamp_ns, q, qd)))
        return self._answer(out)

    def _applies_ours(self, effort):
        """Whether the plant applied one of this loop's recent commands over the period the
        state ends (None: the state does not say). A plant or driver whose own safety holds
        the leg (its command timeout, heartbeat or e-stop) applies its safe torque instead:
        the leg then leaves the model, and the following-error faults that follow are its
        symptom, not this loop's."""
        if effort is None or not np.all(np.isfinite(effort)):
            return None
        # loose enough for a drive that reports its measured torque, not the command
        return any(np.all(np.abs(effort - c) <= APPLIED_RTOL * np.abs(c) + APPLIED_ATOL_NM)
                   for c in self.recent_commands)

    def _answer(self, out):
        ready, dropped = self.ticks.ready()
        out.dropped += dropped
        for (stamp_ns, q, qd), sample in ready:
            # a copy: the controller computes each torque into the same array
            out.commands.append((stamp_ns, self._command(stamp_ns, q, qd, sample, out).copy()))
        for _ in range(out.dropped):
            self.rejects['joint_states'].add('no_model_tick')
        return out

    def _command(self, stamp_ns, q, qd, sample, out):
        t = stamp_ns * 1e-9
        if self._asked_mode is not None:
            name, self._asked_mode = self._asked_mode, None
            # back to track away from the model: the mode holding the leg goes on until the
            # restarted model's tick
            self._track_after_restart = (
                name == 'track' and self.modes.name != 'track'
                and self.restart.ask(stamp_ns, q, qd, sample, keeps_mode=True))
            if not self._track_after_restart:
                self._switch(name, t, q)
        if self._gap_restart:
            self._gap_restart = False
            if self.modes.name == 'track':
                self.restart.ask(stamp_ns, q, qd, sample, keeps_mode=False)
        latched = self.estop.engaged or self.fault_latched
        waiting = self.restart.hold(stamp_ns, q, qd, sample, self.supervisor, latched)
        if self._track_after_restart and not self.restart.under_way:
            self._track_after_restart = False
            self._switch('track', t, q)
        # a return to track's restart: the running mode holds the leg; after a safe period
        # (a fault, the e-stop) the safe torque holds it, as for any restart
        held = waiting and not (self.restart.keeps_mode and self.supervisor.mode == 'running')
        healthy = (t - sample.t <= self.model_timeout and t >= self.fault_until
                   and not self.fault_latched and not held and not self.frozen)
        request = self.restart.take()
        if request is not None:
            out.restart = request
        tau = self.supervisor.command(t, healthy=healthy, estop=self.estop.engaged, qd=qd,
                                      control=lambda: self.modes.torque(
                                          t, q, qd, lambda: self.controller.step(t, sample,
                                                                                 q, qd)))
        # (running after the command: the PID ran, and its model position is this state's)
        if (self.max_error and self.supervisor.mode == 'running' and self.modes.name == 'track'
                and checks.apart(self.controller.model_position, q, self.max_error)):
            self.following_faults += 1
            out.faults += 1
            # again soon after resuming from the last one, with the plant applying this
            # loop's commands: the gains cannot hold the loop
            self.fault_latched = (t < self.fault_until + FOLLOWING_ERROR_LATCH_S
                                  and self.applying is not False)
            self.fault_until = t + self.fault_hold
            tau = self.supervisor.command(t, healthy=False, estop=self.estop.engaged, qd=qd)
        if self.supervisor.mode == 'running' and not self.restart.under_way:
            self._gap_s = None
        self.last_command = tau.copy()
        self.recent_commands.append(self.last_command)
        self.commands += 1
        self.stats.record(t, t, t)
        return tau

    def _switch(self, name, t, q):
        """Take operating mode `name` at this state, blended from the last command; while
        running, the mode's blend takes over from the safe torque's ramp (the last command
        holds it); otherwise the supervisor's ramp brings it in when control resumes."""
        running = self.supervisor.mode == 'running'
        if running:
            self.supervisor.ramp.stop()
        self.modes.request(name, t, q, self.last_command if running else None)

    def status(self, now_ns=None):
        """Its core.safety.health.Status (docs/safety.md, the controller's rows). now_ns :
        this node's clock, the one on_state takes, for the age of the joint states where the
        schedule times them out (real time); None judges at the newest state."""
        rejected = sum(self.recent.since(topic, r.total) for topic, r in self.rejects.items())
        statuses = [health.Status(health.OK, '')]
        last_ns = self.states.last_ns
        states_age = None
        if now_ns is not None and last_ns is not None and self.gap_timeout is not None:
            states_age = (now_ns - last_ns) * 1e-9
        if self.estop.engaged:
            statuses.append(health.Status(health.ERROR, 'e-stop latched'))
        elif self.fault_latched:
            statuses.append(health.Status(
                health.ERROR, 'following-error fault latched (a second one within '
                f'{FOLLOWING_ERROR_LATCH_S:g} s of resuming): ~/reset_estop to clear'))
        elif (last_ns is not None and self.supervisor.mode != 'running'
              and last_ns * 1e-9 < self.fault_until):
            statuses.append(health.Status(health.ERROR, 'following-error fault'))
        elif self.sample is None or last_ns is None:
            statuses.append(health.Status(health.STALE, 'no model tick yet'
                                          if self.sample is None else 'no joint state yet'))
        elif self.frozen:
            age = None if now_ns is None else self.driver.age(now_ns * 1e-9)
            statuses.append(health.input_status("the driver's measurements", age, True))
        elif states_age is not None and states_age > self.gap_timeout:
            # the input that is missing: the states stopped (whatever else is stale then
            # follows from it, the controller's own freeze included)
            statuses.append(health.input_status('joint states', states_age, True))
        elif self._gap_s is not None:
            # the safe period a gap in the states began, still under way
            statuses.append(health.input_status('joint states', self._gap_s, True))
            if self.restart.under_way:
                statuses.append(health.Status(health.WARN, 'restarting the model'))
        elif self.restart.under_way or self.supervisor.mode != 'running':
            # the model's age at the newest state: the clock of the messages, in either
            # schedule (no state at all is the plant's report to make); named while the
            # ticks are stale even with a restart asked for, which a safe period of
            # model_restart_after_s asks while they still are (a stalled or dead model
            # node): the restart waits for those ticks
            age = last_ns * 1e-9 - self.sample.t
            if self.supervisor.mode != 'running' and (age > self.model_timeout
                                                      or not self.restart.under_way):
                statuses.append(health.input_status('model ticks', age, True))
            if self.restart.under_way:
                statuses.append(health.Status(health.WARN, 'restarting the model'))
        if rejected:
            statuses.append(health.Status(health.WARN, f'{rejected} inputs rejected since '
                                          'the last report'))
        return health.worst(*statuses)

    def diagnostics(self):
        mode = self.mode
        last_ns = self.states.last_ns
        running = mode == 'running'
        if self.fault_latched and not self.estop.engaged:
            mode = 'following error latched'
        elif (last_ns is not None and self.supervisor.mode != 'running'
              and last_ns * 1e-9 < self.fault_until):
            mode = 'following error'
        elif self.restart.under_way and not running:
            mode = 'restarting the model'
        if running:
            # a return to track's restart: the mode that holds the leg meanwhile
            mode = ', '.join([*([self.modes.name] if self.modes.name != 'track' else []),
                              *(['restarting the model'] if self.restart.under_way else [])])
            mode = f'running ({mode})' if mode else 'running'
        values = {'mode': mode if mode.startswith('running') or mode == 'waiting for the model'
                  else f'SAFE TORQUE ({mode})',
                  'operating_mode': self.modes.name, 'mode_switches': self.modes.switches,
                  'safe_mode_entries': self.supervisor.safe_entries,
                  'model_restarts': self.restart.restarts,
                  'model_restart_requests': self.restart.requests,
                  'following_error_faults': self.following_faults,
                  'following_error_latched': self.fault_latched,
                  'estop_engaged': self.estop.engaged, 'commands': self.commands,
                  **({'driver_frozen_states': self.frozen_states} if self.driver else {})}
        for topic, rejects in self.rejects.items():
            values.update(rejects.summary(topic))
        summary = self.stats.summary()
        values.update({f'state_{k}': v for k, v in summary.items()
                       if k in ('rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms')})
        return values

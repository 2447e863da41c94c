"""The graph's runtime loops as plain objects: what each node decides, without ROS.

A node decodes its inputs, hands them to its loop, and publishes what the loop returns; the
loop owns the input checks, the timing decisions (stale inputs, gaps, timeouts, the lockstep
grid), the modes and the safety supervisor. Every time is passed in (ns stamps on the
messages' clock, s on a monotonic clock for watchdogs), so the tests drive the loops
directly, and lockstep stays equal to the offline simulator.

* ``ControllerLoop``: loop 2, the joint controller (one command per plant state).
* ``PlantLoop``: the emulated leg and its actuators' safety side (watchdog, e-stop, ramp).
* ``ModelLoop``: loop 1, the reference model on its tick grid.

Each loop is driven by one thread. The e-stop latch (``safety.EStop``) is the one piece a
second thread writes: the node's executor sets it, and the loop reads ``engaged`` each cycle.
"""
import collections

import numpy as np

from exo_rmrctc.core import safety
from exo_rmrctc.core.controllers import JointController
from exo_rmrctc.core.controllers import ModelSample
from exo_rmrctc.core.controllers import ReferenceModel
from exo_rmrctc.core.hardware import Encoder
from exo_rmrctc.core.kinematics import position_limits
from exo_rmrctc.core.plant import Plant
from exo_rmrctc.core.timing import extrapolate
from exo_rmrctc.core.timing import Histogram
from exo_rmrctc.core.timing import ModelGrid
from exo_rmrctc.core.timing import PeriodStats

__all__ = ['ControllerLoop', 'PlantLoop', 'ModelLoop', 'MAX_STEP', 'RESTART_TOLERANCE',
           'RESTART_REPEAT_S', 'FOLLOWING_ERROR_HOLD_S', 'LOCKSTEP_TICKS_KEPT',
           'LOCKSTEP_STATES_KEPT']

MAX_STEP = 10   # base periods: the longest stall the plant integrates as elapsed time
# rad: leaving a long safe period with the leg this far from the model on some joint, the
# model restarts from the leg's pose (closer, the model is where the leg is already)
RESTART_TOLERANCE = np.radians(1.0)
# s: a restart request not answered this long after it was sent is sent again, from the pose
# the leg has then. A request published before the model's reader has matched a just-started
# controller's writer is lost (the topic is volatile), or repaired late.
RESTART_REPEAT_S = 0.2
# s: the safe period after a following-error fault when model restarts are off
# (model_restart_after_s 0); otherwise that one, so that the model restarts
FOLLOWING_ERROR_HOLD_S = 0.5
# Lockstep: the model ticks the controller keeps at hand, and the states that may wait for
# theirs. In the graph one state waits at a time (the plant waits for each command); a
# replay does not wait, and a controller that lags behind it then takes a run of states
# before the ticks that came between them, or a tick before the last states of the period
# before it. Kept in order, each is still answered with its own step's tick.
LOCKSTEP_TICKS_KEPT = 100         # model periods: one second at 100 Hz
LOCKSTEP_STATES_KEPT = 1000       # base periods: one second at 1 kHz, the topics' depth


class ControllerLoop:
    """Loop 2: the PID of Eq 54, once per valid plant state.

    p : the joint_controller parameters (core.params); friction : FrictionModel for tau_f,
    or None. A command is (stamp_ns of the state it answers, (n,) torque N m). on_state
    returns (command or None, reject reason or None); on_model returns (commands, reject
    reason or None), commands a list in the order of the states they answer.

    Real time: each state is answered at once with the newest model tick (a state that came
    before the first tick is answered by it). Lockstep: a state waits, in order, for the
    model tick its step needs (of LOCKSTEP_TICKS_KEPT kept), so a tick can answer several
    states. A state whose tick has passed without it (lost, or older than the ticks kept),
    or one pushed out of LOCKSTEP_STATES_KEPT waiting states, is dropped and counted
    (no_model_tick).

    Leaving a safe period of model_restart_after_s or longer with the leg away from the
    model (RESTART_TOLERANCE), the loop asks the model to restart from the measured pose:
    take_restart() then returns (stamp_ns, q, qd) once, for /exo/model_restart, and the safe
    torque holds until the restarted model's tick arrives: stamped at or after the request,
    and within RESTART_TOLERANCE of the requested pose as the model takes it (clipped to the
    ranges of motion; a sagged leg can rest on its end stop, beyond them). Ticks of the model
    that has not restarted yet (the request is late) do not count. A request that no such
    tick answers within RESTART_REPEAT_S is sent again from the leg's pose then. Control
    then resumes as after any safe period, from a model that starts where the leg is.

    A joint further than max_following_error_deg from the model, while the PID drives the
    leg, is a following-error fault: on a host too slow for the loop, the delays can outgrow
    what the gains tolerate, and the loop then oscillates ever wider. That state's command is
    already the safe torque, which then holds for model_restart_after_s
    (FOLLOWING_ERROR_HOLD_S if that is 0); control resumes as after any long safe period,
    from a restarted model.
    """

    def __init__(self, p, friction=None):
        if p['pid_inertia'] != 'none':
            # /exo/model_state carries no mass matrix: the weighted PID is offline only
            raise ValueError(f"parameter pid_inertia: must be 'none' in the graph; 'model' "
                             f"runs in the offline simulator only (pid_inertia: "
                             f"{p['pid_inertia']!r})")
        if p['observer_hz'] != 0.0:
            raise ValueError(f"parameter observer_hz: must be 0 in the graph; the observer "
                             f"needs the model's mass matrix, which /exo/model_state does not "
                             f"carry (observer_hz: {p['observer_hz']})")
        self.names = list(p['joints'])
        self.n = len(self.names)
        self.lockstep = bool(p['lockstep'])
        self.grid = ModelGrid(p['base_period_s'], p['model_rate_ratio'])
        self.states = safety.StateCheck(self.names, 0 if self.lockstep
                                        else int(p['max_state_age_s'] * 1e9))
        self.state_timeout = p['state_timeout_s']
        self.model_timeout = p['model_timeout_s']
        self.controller = JointController(
            p['kp'], p['ki'], p['kv'], p['effort_limit'], p['base_period_s'],
            friction=friction if p['friction_feedforward'] else None)
        # load the compiled kernels now, not inside the first real period
        zero = np.zeros(self.n)
        self.controller.step(0.0, ModelSample(0.0, zero, zero, zero, zero), zero, zero)
        self.controller.reset()
        safety.warm_up()
        self.estop = safety.EStop()
        # in real time it may start next to a moving leg (a restart): its first commands ramp
        self.supervisor = safety.Supervisor(p['safe_damping'], p['effort_limit'],
                                            p['resume_ramp_s'], self.controller.reset,
                                            mode='running' if self.lockstep else 'safe')
        self.rejects = {'joint_states': safety.Rejects(), 'model_state': safety.Rejects()}
        self.stats = PeriodStats(p['base_period_s'])      # periods between answered states
        self.sample = None
        self.sample_ns = None
        self.ticks = collections.OrderedDict()   # lockstep: stamp_ns -> ModelSample, in order
        # states still to answer (stamp_ns, q, qd): in real time only the newest
        self.pending = collections.deque(maxlen=LOCKSTEP_STATES_KEPT if self.lockstep else 1)
        self.commands = 0
        self.restart_after = p['model_restart_after_s']
        self.restart_ns = None        # a restart was asked for at this state stamp
        self.restart_q = None         # rad: the pose the model restarts from (clipped)
        self.repeat_ns = int(round(RESTART_REPEAT_S * 1e9))
        self._restart = None          # the request, until the node takes it
        self.restarts = 0
        self.restart_requests = 0     # restarts plus the requests sent again
        self.restart_repeat = False   # the last request is one sent again
        self.lower, self.upper = position_limits()
        self.max_error = np.radians(p['max_following_error_deg'])
        self.fault_hold = self.restart_after or FOLLOWING_ERROR_HOLD_S
        self.fault_until = -np.inf    # s: the safe torque holds until then after a fault
        self.following_faults = 0

    @property
    def mode(self):
        if self.sample is None:
            return 'waiting for the model'
        return self.supervisor.mode

    def reject(self, topic, reason):
        """Count a dropped input (e.g. 'malformed': it did not decode)."""
        self.rejects[topic].add(reason)
        return None, reason

    def on_model(self, tick, reason=None):
        """A /exo/model_state tick as the contract's codec decodes it: its time t (s) and
        the blocks position, velocity, acceleration and effort (tau_M), or the reason it
        was rejected."""
        if reason is None and self.sample is not None and tick.t <= self.sample.t:
            reason = 'stamp_backwards'
        if reason is not None:
            self.rejects['model_state'].add(reason)
            return [], reason
        # writable copies: see StateCheck
        self.sample = ModelSample(tick.t, *(np.array(tick[name], dtype=float) for name in (
            'position', 'velocity', 'acceleration', 'effort')))
        self.sample_ns = int(round(tick.t * 1e9))
        if self.lockstep:
            self.ticks[self.sample_ns] = self.sample
            if len(self.ticks) > LOCKSTEP_TICKS_KEPT:
                self.ticks.popitem(last=False)
        commands = []
        while self.pending:
            command = self._try_command()
            if command is None:
                break
            # a copy: the controller computes each torque into the same array
            commands.append((command[0], command[1].copy()))
        return commands, None

    def on_state(self, stamp_ns, names, q, qd, now_ns):
        """A /joint_states message. names : None when the message is in joint order (the
        codec checked its names), else the names it carries; now_ns : this node's clock (used
        in real time only, for the state's age)."""
        last_ns = self.states.last_ns
        reason, q, qd = self.states.check(stamp_ns, names, q, qd, now_ns)
        if reason is not None:
            return self.reject('joint_states', reason)
        gap = None if last_ns is None else (stamp_ns - last_ns) * 1e-9
        if not self.lockstep and gap is not None and gap > self.state_timeout:
            # states stopped for a while: hold the safe torque for this one, ramp back after
            self.supervisor.command(stamp_ns * 1e-9, False, self.estop.engaged, None, qd)
        if self.lockstep and len(self.pending) == self.pending.maxlen:
            self.rejects['joint_states'].add('no_model_tick')   # the oldest is pushed out
        self.pending.append((stamp_ns, q, qd))
        return self._try_command(), None

    def _try_command(self):
        """The command for the oldest waiting state, or None while it must wait (lockstep:
        for its tick, dropping on the way the states whose tick has passed)."""
        sample = self.sample
        while True:
            if not self.pending or self.sample is None:
                return None
            stamp_ns, q, qd = self.pending[0]
            if not self.lockstep:
                break
            tick_ns = self.grid.tick_of(stamp_ns)
            if tick_ns in self.ticks:
                sample = self.ticks[tick_ns]
                break
            if tick_ns > self.sample_ns:
                return None                 # the tick this step needs is still on its way
            self.pending.popleft()
            self.rejects['joint_states'].add('no_model_tick')
        self.pending.popleft()
        t = stamp_ns * 1e-9
        healthy = (t - sample.t <= self.model_timeout and t >= self.fault_until
                   and self._restarted(stamp_ns, t, q, qd, sample))
        tau = self.supervisor.command(t, healthy, self.estop.engaged,
                                      lambda: self.controller.step(t, sample, q, qd), qd)
        # (running after the command: the PID ran, and its model position is this state's)
        if (self.max_error and self.supervisor.mode == 'running'
                and np.max(np.abs(self.controller.model_position - q)) > self.max_error):
            self.following_faults += 1
            self.fault_until = t + self.fault_hold
            tau = self.supervisor.command(t, False, self.estop.engaged, None, qd)
        self.commands += 1
        self.stats.record(t, t, t)
        return stamp_ns, tau

    def _restarted(self, stamp_ns, t, q, qd, sample):
        """False while a model restart is due or under way (hold the safe torque); sample:
        the model tick this state's command uses."""
        if self.restart_ns is None:
            if (self.supervisor.mode == 'running' or self.estop.engaged
                    or not self.restart_after
                    or t - self.supervisor.safe_since < self.restart_after):
                return True
            model_q = extrapolate(sample.q, sample.qd, sample.qdd, t - sample.t)[0]
            if np.abs(model_q - q).max() <= RESTART_TOLERANCE:
                return True
            self.restarts += 1
            self._ask_restart(stamp_ns, q, qd, repeat=False)
        if (sample.t < self.restart_ns * 1e-9
                or np.abs(sample.q - self.restart_q).max() > RESTART_TOLERANCE):
            # not the restarted model yet
            if stamp_ns - self.restart_ns >= self.repeat_ns:
                self._ask_restart(stamp_ns, q, qd, repeat=True)
            return False
        self.restart_ns = self.restart_q = None
        return True

    def _ask_restart(self, stamp_ns, q, qd, repeat):
        self.restart_ns = stamp_ns
        self.restart_repeat = repeat
        self.restart_q = np.clip(q, self.lower, self.upper)
        self._restart = (stamp_ns, q.copy(), qd.copy())
        self.restart_requests += 1

    def take_restart(self):
        """The model restart to publish, once: (stamp_ns, q, qd), or None (restart_repeat
        tells a request sent again from a new restart)."""
        request, self._restart = self._restart, None
        return request

    def diagnostics(self):
        mode = self.mode
        if self.restart_ns is not None:
            mode = 'restarting the model'
        elif (self.states.last_ns is not None and self.supervisor.mode != 'running'
              and self.states.last_ns * 1e-9 < self.fault_until):
            mode = 'following error'
        values = {'mode': mode if mode in ('running', 'waiting for the model') else
                  f'SAFE TORQUE ({mode})', 'safe_mode_entries': self.supervisor.safe_entries,
                  'model_restarts': self.restarts,
                  'model_restart_requests': self.restart_requests,
                  'following_error_faults': self.following_faults,
                  'estop_engaged': self.estop.engaged, 'commands': self.commands}
        for topic, rejects in self.rejects.items():
            values.update(rejects.summary(topic))
        summary = self.stats.summary()
        values.update({f'state_{k}': v for k, v in summary.items()
                       if k in ('rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms')})
        return values


class PlantLoop:
    """The emulated leg at the base rate, with the safety of a careful driver.

    p : the plant_simulator parameters; setup : core.setup.Setup (the plant's model and
    friction, the trajectory's first pose). Commands come checked by the contract's codec
    (io/topics.py); with no valid command for command_timeout_s (real time)
    or under the e-stop, the actuators apply the safe torque through a safety.Supervisor,
    and returning commands ramp in over resume_ramp_s.

    Real time: cycle(stamp_ns, mono_s) integrates the time since the last cycle with the
    latest command. Lockstep: on_command() integrates one period with each command while the
    plant waits for one, and advances the step counter; the node publishes what it returns.
    """

    def __init__(self, p, setup):
        self.names = list(p['joints'])
        self.n = len(self.names)
        self.lockstep = bool(p['lockstep'])
        self.dt = p['base_period_s']
        self.dt_ns = int(round(self.dt * 1e9))
        self.friction_ratio = int(p['friction_ratio'])
        self.clock_ratio = int(p['clock_ratio'])
        self.end_ns = int(round(p['duration_s'] * 1e9))
        self.plant = Plant(setup.plant_model, setup.plant_friction, self.dt, p['effort_limit'],
                           p['substeps_min'], end_stops=p['end_stops'])
        q0, qd0, _ = setup.trajectory.sample_at(0.0)
        self.plant.reset(q0, qd0)
        self.plant.warm_up()
        safety.warm_up()
        self.encoder = Encoder(p['encoder_bits'], p['velocity_filter_hz'], self.dt)
        self.encoder.reset(self.plant.q, self.plant.qd)
        self.command = np.zeros(self.n)
        self.watchdog = safety.Watchdog(p['command_timeout_s'])
        self.estop = safety.EStop()
        # Commands that flow before the start are used as they are, from the first step (a
        # ramp from the safe torque would let the leg sag under gravity while it lasts); with
        # none in time the first step is already the safe torque, and commands ramp in later.
        self.supervisor = safety.Supervisor(p['safe_damping'], p['effort_limit'],
                                            p['resume_ramp_s'], lambda: None, mode='running')
        self.rejects = safety.Rejects()
        self.started = not p['start_paused']
        self.waiting = False          # lockstep: a state is out, its command not yet in
        self.step_k = 0
        self.commands = 0
        self.latency = Histogram()    # state sent -> its command received (s)
        self._state_sent_ns = None
        self._last_ns = 0

    @property
    def mode(self):
        return self.supervisor.mode

    def start(self):
        """Release the brakes; True the first time (lockstep: publish the first state)."""
        first = not self.started
        self.started = True
        return first

    def measured(self):
        """(q, qd) of the state to publish now, as the plant's encoder reads them (call once
        per published state: the velocity estimate steps with it)."""
        if self.encoder.exact:
            return self.plant.q, self.plant.qd
        return self.encoder.measure(self.plant.q, self.plant.qd)

    def state_sent(self, wall_ns):
        """The node published the state at wall_ns (for the latency to its command)."""
        self._state_sent_ns = wall_ns

    def _torque(self, t, timed_out):
        command = self.command
        return self.supervisor.command(t, not timed_out, self.estop.engaged, lambda: command,
                                       self.plant.qd)

    def on_command(self, data, received_wall_ns, mono_s, reason=None):
        """A command (n,) N m as the contract's codec decodes it, or the reason it was
        rejected. Returns (reject reason or None, stepped): in lockstep, stepped is the step
        just integrated (then publish_step()); else None."""
        if reason is not None:
            self.rejects.add(reason)
            return reason, None
        data = np.asarray(data, dtype=float)
        if self._state_sent_ns is not None:
            self.latency.add((received_wall_ns - self._state_sent_ns) * 1e-9)
        self.command = data.copy()
        self.commands += 1
        self.watchdog.feed(mono_s)
        if not (self.lockstep and self.started and self.waiting):
            return None, None
        # lockstep: the command for step k is in; integrate [t_k, t_k+1] (time stands still
        # without commands, so only the e-stop applies here, on sim time: deterministic)
        k = self.step_k
        self.plant.step(self._torque(k * self.dt, False))
        self.step_k += 1
        return None, k

    def friction_due(self, k):
        return k % self.friction_ratio == 0

    def publish_step(self):
        """Lockstep: (state stamp ns, publish /clock) for the current step; afterwards the
        plant waits for that state's command unless the run has reached duration_s."""
        t_ns = self.step_k * self.dt_ns
        self.waiting = not (self.end_ns and t_ns >= self.end_ns)
        return t_ns, self.step_k % self.clock_ratio == 0

    def cycle(self, stamp_ns, mono_s, k):
        """Real time, cycle k at stamp_ns (the state's stamp): integrate since the last cycle
        with the latest command held. After a stall the leg has moved for the whole stall, as
        a real one would (capped at MAX_STEP periods), in steps of at most one period.
        Returns the stamp of the friction sample to publish, or None."""
        friction_ns = None
        if self.started:
            elapsed = (stamp_ns - self._last_ns) * 1e-9 if self._last_ns else self.dt
            elapsed = min(max(elapsed, 0.1 * self.dt), MAX_STEP * self.dt)
            timed_out = self.watchdog.expired(mono_s)
            steps = max(1, int(round(elapsed / self.dt)))
            for _ in range(steps):
                self.plant.step(self._torque(mono_s, timed_out), elapsed / steps)
            if self.friction_due(k):
                friction_ns = self._last_ns or stamp_ns - self.dt_ns
        self._last_ns = stamp_ns
        return friction_ns

    def diagnostics(self, mono_s):
        mode = self.mode
        values = {'mode': ('lockstep' if self.lockstep else 'realtime')
                  + ('' if self.started else ', paused')
                  + ('' if mode == 'running' else
                     f', SAFE TORQUE ({"e-stop" if mode == "estop" else "command timeout"})'),
                  'estop_engaged': self.estop.engaged,
                  'estop_engagements': self.estop.engagements,
                  'command_timeouts': self.watchdog.expirations,
                  'safe_mode_entries': self.supervisor.safe_entries,
                  'commands_received': self.commands,
                  'rejected_messages': self.rejects.total, **self.rejects.summary('commands'),
                  'plant_substeps': self.plant.substeps}
        age = self.watchdog.age(mono_s)
        values['command_age_ms'] = 'never' if age is None else 1e3 * age
        if self.lockstep:
            values['sim_time_s'] = self.step_k * self.dt
        if self.latency.n:
            values['state_to_command_p50_ms'] = 1e3 * self.latency.percentile(50)
            values['state_to_command_p99_ms'] = 1e3 * self.latency.percentile(99)
        return values


class ModelLoop:
    """Loop 1: the reference model, ticking on its grid (model_rate_ratio base periods).

    p : the model_node parameters; model : the controller's LowerLimbModel. A tick uses the
    latest reference moved to the tick time with its own velocity and acceleration; ticks
    missed in real time are stepped in turn, so the model's time never slips. References
    are checked (length, finite, in range, newer than the last); positions outside the
    ranges of motion are clamped to them. In real time, with no valid reference for
    reference_timeout_s, watch() holds the model's last position at rest until references
    return. Both return the ticks to publish: [(tick_ns, ModelSample)].

    on_restart() (a /exo/model_restart request): at the first tick at or after its stamp
    the model restarts from the measured pose and velocity, and rejoins the reference along
    a minimum-jerk blend over rejoin_s, so the leg is led back instead of pulled.
    """

    def __init__(self, p, model):
        self.n = len(p['joints'])
        self.lockstep = bool(p['lockstep'])
        self.grid = ModelGrid(p['base_period_s'], p['model_rate_ratio'])
        self.period_ns = self.grid.period_ns
        self.timeout = p['reference_timeout_s']
        self.model = ReferenceModel(model, p['kp'], p['kv'], self.period_ns * 1e-9,
                                    include_coriolis=p['include_coriolis'])
        # load the compiled kernels now, not at the first reference (which resets the model)
        zero = np.zeros(self.n)
        self.model.reset(zero)
        self.model.step(zero, zero, zero)
        self.model.reset(zero)
        safety.warm_up()
        self.lower, self.upper = position_limits()
        self.rejects = safety.Rejects()
        self.next_tick_ns = None
        self.ticks = 0
        self.clamped = 0
        self.last_stamp = None
        self.received = None          # mono s of the last valid reference
        self.holding = None           # the position held while the reference is stale
        self.hold_episodes = 0
        self.rejoin_ns = int(round(p['rejoin_s'] * 1e9))
        self.restart = None           # a pending request (stamp_ns, q, qd)
        self.rejoin = None            # (tick_ns, pose) of the last restart, while it blends
        self.restarts = 0
        self.restart_rejects = safety.Rejects()

    @property
    def mode(self):
        if self.holding is not None:
            return 'HOLDING (reference stale)'
        if self.rejoin is not None:
            return 'rejoining the reference'
        return 'running' if self.ticks else 'waiting for the reference'

    def set_gains(self, updates):
        for name, value in updates.items():
            setattr(self.model, name, np.asarray(value, dtype=float))

    def on_reference(self, ref, mono_s, reason=None):
        """A /exo/reference sample as the contract's codec decodes it (t, position, velocity,
        acceleration), or the reason it was rejected. Returns (ticks, reject reason or None,
        clamped)."""
        if reason is None and self.last_stamp is not None and ref.t <= self.last_stamp:
            reason = 'stamp_backwards'
        if reason is not None:
            self.rejects.add(reason)
            return [], reason, False
        stamp = ref.t
        self.last_stamp = stamp
        self.received = mono_s
        self.holding = None
        # writable copies: see safety.StateCheck
        ref = [np.array(ref[name], dtype=float) for name in ('position', 'velocity',
                                                              'acceleration')]
        outside = (ref[0] < self.lower - 1e-9) | (ref[0] > self.upper + 1e-9)
        clamped = bool(np.any(outside))
        if clamped:
            self.clamped += 1
            ref = [np.where(outside, np.clip(ref[0], self.lower, self.upper), ref[0]),
                   np.where(outside, 0.0, ref[1]), np.where(outside, 0.0, ref[2])]
        return self.advance(ref, int(round(stamp * 1e9))), None, clamped

    def on_restart(self, restart, reason=None):
        """A /exo/model_restart request as the contract's codec decodes it (t, position,
        velocity), or the reason it was rejected. Returns a reject reason or None."""
        if reason is not None:
            self.restart_rejects.add(reason)
            return reason
        q, qd = (np.array(restart[name], dtype=float) for name in ('position', 'velocity'))
        self.restart = (int(round(restart.t * 1e9)), np.clip(q, self.lower, self.upper), qd)
        self.restarts += 1
        return None

    def _blend(self, tick_ns, q_r, qd_r, qdd_r):
        """The reference as the model follows it after a restart: from the restart pose to
        the reference with s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 over rejoin_s."""
        start_ns, pose = self.rejoin
        tau = (tick_ns - start_ns) / self.rejoin_ns
        if tau >= 1.0:
            self.rejoin = None
            return q_r, qd_r, qdd_r
        T = self.rejoin_ns * 1e-9
        s = tau ** 3 * (10 + tau * (-15 + 6 * tau))
        s1 = 30 * tau ** 2 * (1 - tau) ** 2 / T
        s2 = 60 * tau * (1 - tau) * (1 - 2 * tau) / T ** 2
        d = q_r - pose
        return pose + s * d, s1 * d + s * qd_r, s2 * d + 2 * s1 * qd_r + s * qdd_r

    def watch(self, now_ns, mono_s):
        """Real time: a stale reference means holding the model's position at rest."""
        if self.lockstep or self.next_tick_ns is None or mono_s - self.received < self.timeout:
            return []
        if self.holding is None:
            self.holding = self.model.q.copy()
            self.hold_episodes += 1
        zero = np.zeros(self.n)
        return self.advance([self.holding, zero, zero], now_ns)

    def advance(self, ref, stamp_ns):
        """Step the model over every tick up to stamp_ns with the reference ref at stamp_ns."""
        out = []
        if self.next_tick_ns is None:
            # the first tick: the model grid point at or after the first reference
            self.next_tick_ns = self.grid.next_tick(stamp_ns)
            self.model.reset(*self.at(ref, stamp_ns, self.next_tick_ns)[:2],
                             self.next_tick_ns * 1e-9)
        while stamp_ns >= self.next_tick_ns:
            tick = self.next_tick_ns
            if self.restart is not None and tick >= self.restart[0]:
                _stamp, q, qd = self.restart
                self.restart = None
                self.model.reset(q, qd, tick * 1e-9)
                self.rejoin = (tick, q)
            target = self.at(ref, stamp_ns, tick)
            if self.rejoin is not None:
                target = self._blend(tick, *target)
            out.append((tick, self.model.step(*target)))
            self.next_tick_ns += self.period_ns
            self.ticks += 1
        return out

    @staticmethod
    def at(ref, stamp_ns, tick_ns):
        """The reference moved from its stamp to the tick time with its own acceleration
        (exact in lockstep, where the two coincide)."""
        q, qd, qdd = ref
        return (*extrapolate(q, qd, qdd, (tick_ns - stamp_ns) * 1e-9), qdd)

    def diagnostics(self, mono_s):
        return {'mode': self.mode, 'ticks': self.ticks, 'hold_episodes': self.hold_episodes,
                'restarts': self.restarts,
                'clamped_references': self.clamped, 'rejected_messages': self.rejects.total,
                **self.rejects.summary('reference'), **self.restart_rejects.summary('restart'),
                'reference_age_ms': 'never' if self.received is None else
                1e3 * (mono_s - self.received),
                'model_period_ms': self.period_ns * 1e-6,
                'include_coriolis': self.model.include_coriolis}

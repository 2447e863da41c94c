"""The emulated leg at the base rate, as the plant simulator node runs it: a plant engine
(core/plants/engines.py) behind the safety of a careful driver (core/safety/actuator_guard.py).

Every time is passed in (ns stamps, s on a monotonic clock for the watchdog), so the tests
drive it directly. The node publishes what it returns, and logs what it recorded
(take_events) from a thread of its own: the loop itself never logs.
"""
import collections

import numpy as np

from exo_rmrctc.core.loops.timing import Histogram
from exo_rmrctc.core.plants.engines import make_plant
from exo_rmrctc.core.plants.sensors import CommandDelay
from exo_rmrctc.core.plants.sensors import Encoder
from exo_rmrctc.core.safety.actuator_guard import ActuatorGuard

__all__ = ['PlantLoop', 'MAX_STEP', 'CHANGES_KEPT', 'REFUSED_KEPT']

# base periods: the longest stall the plant integrates as elapsed time. A real leg moves
# through the whole of a host's stall on the torque it was last given; the default command
# timeout (command_timeout_s in core/params.py, MAX_STEP periods) is where its driver would
# stop holding that torque anyway, and a 1-CPU host's stalls stay below it
# (bench/bench_host_stalls.py prints them), so that an offline run can replay them
# (--delay-from).
MAX_STEP = 50
# what the loop keeps for the log between two takes (take_events): the actuators' mode
# changes, and the refused commands' reasons (a flood's worth of a second at the topic's
# depth). Beyond them the oldest go, from the log only: /diagnostics counts every one. Deques,
# whose append and popleft need no lock the loop could wait on.
CHANGES_KEPT = 100
REFUSED_KEPT = 1000


class PlantLoop:
    """The emulated leg at the base rate, with the safety of a careful driver.

    p : the plant_simulator parameters; setup : core.run_setup.Setup (the plant's model and
    friction, the trajectory's first pose). Commands come checked by the contract's codec
    (io/topics.py) and pass the ActuatorGuard: with no valid command for command_timeout_s
    (real time) or under the e-stop, the actuators apply the safe torque, and returning
    commands ramp in over resume_ramp_s; torques are limited to the effort limits and
    fade near the end stops.

    Real time: cycle(stamp_ns, mono_s, k) integrates the time since the last cycle with the
    latest command. Lockstep (the schedule publishes the clock): publish_step() sends the
    state of the current step and waits for its command; on_command() then integrates one
    period with it and advances the step counter; the node publishes what it returns. Time
    stands still without commands, so no watchdog applies there, and no command is late
    (the schedule's timeout). In real time a command's age counts from its receipt: one
    that waited in the queue past command_timeout_s (a stall of the plant's process) is
    refused as stale, and the stall is a command timeout (ActuatorGuard.accept).

    The loop logs nothing: a log call's first-time work (rclpy finds its caller's source
    with inspect) would stall the cycle. It records the actuators' mode changes and the
    commands it refused, which take_events() hands to whoever logs them.
    """

    def __init__(self, p, setup, schedule):
        self.names = list(p['joints'])
        self.n = len(self.names)
        self.schedule = schedule
        self.dt = p['base_period_s']
        self.dt_ns = int(round(self.dt * 1e9))
        self.friction_ratio = int(p['friction_ratio'])
        self.clock_ratio = int(p['clock_ratio'])
        # the actuators' own delay, delay_periods (in real time on top of the host's): each
        # step's command acts that many steps later, as in the offline simulator
        self.delay = CommandDelay(p['delay_periods'])
        self.delay.warm_up(self.n)
        self.end_ns = int(round(schedule.duration_s * 1e9))
        self.plant = make_plant(p['engine'], setup.plant_model, setup.plant_friction, self.dt,
                                p)
        q0, qd0, _ = setup.trajectory.sample_at(0.0)
        self.plant.reset(q0, qd0)
        self.plant.warm_up()
        self.guard = ActuatorGuard.from_params(p)
        self.guard.warm_up()
        self.estop = self.guard.estop
        # lockstep's schedule has no timeouts: its commands are never stale
        self.watched = schedule.timeout(p['command_timeout_s']) is not None
        self._mode = self.guard.mode
        self._changes = collections.deque(maxlen=CHANGES_KEPT)   # (mono_s, mode, why)
        self._refused = collections.deque(maxlen=REFUSED_KEPT)    # reasons
        self.encoder = Encoder(p['encoder_bits'], p['velocity_filter_hz'], self.dt)
        self.encoder.reset(self.plant.q, self.plant.qd)
        self.encoder.warm_up()
        self._read_dt = None        # s the last cycle's last step took (None: one period)
        self.command = np.zeros(self.n)
        self.started = not p['start_paused']
        self.waiting = False          # lockstep: a state is out, its command not yet in
        self.step_k = 0               # steps integrated (lockstep), or the cycle (real time)
        self.estop_step = None        # the step at which the e-stop last engaged
        self.latency = Histogram()    # state sent -> its command received (s)
        self._state_sent_ns = None
        self._last_ns = 0
        # /effort_controller/commands taken and left unapplied: behind a controller_manager
        # only its commands count (plant_simulator's behind_controller_manager)
        self.bypassed = 0

    @property
    def mode(self):
        return self.guard.mode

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
        return self.encoder.measure(self.plant.q, self.plant.qd, self._read_dt)

    def state_sent(self, wall_ns):
        """The node published the state at wall_ns (for the latency to its command)."""
        self._state_sent_ns = wall_ns

    def on_estop(self):
        """The e-stop engaged (the node's executor): remember the step it came at."""
        self.estop_step = self.step_k

    def on_command(self, data, received_wall_ns, mono_s, reason=None, received_s=None):
        """A command (n,) N m as the contract's codec decodes it, or the reason it was
        rejected, taken at mono_s and received at received_s (s, monotonic; None: mono_s).
        Returns (reject reason or None, stepped): in lockstep, stepped is the step just
        integrated (then publish_step()); else None. A stale command (received more than
        command_timeout_s before it is taken, in real time) is refused: 'stale'."""
        reason = self.guard.accept(data, reason, mono_s, received=received_s,
                                   watched=self.watched)
        if reason is not None:
            self._refused.append(reason)
            return reason, None
        if self._state_sent_ns is not None:
            self.latency.add((received_wall_ns - self._state_sent_ns) * 1e-9)
        self.command = np.array(data, dtype=float)
        if not (self.started and self.waiting):
            return None, None
        # lockstep: the command for step k is in; integrate [t_k, t_k+1] (time stands still
        # without commands, so only the e-stop applies here, on sim time: deterministic)
        k = self.step_k
        plant = self.plant
        plant.step(self.guard.torque(k * self.dt, plant.q, plant.qd,
                                     self.delay.step(self.command), self.dt,
                                     watched=self.watched))
        self.step_k += 1
        self._note_mode(mono_s)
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
        a real one would (capped at MAX_STEP periods), in steps of at most one period, and
        the encoder has read each of them.
        Returns the stamp of the friction sample to publish, or None."""
        friction_ns = None
        if self.started:
            since = (stamp_ns - self._last_ns) * 1e-9 if self._last_ns else self.dt
            elapsed = min(max(since, 0.1 * self.dt), MAX_STEP * self.dt)
            timed_out = self.guard.timed_out(mono_s, since if self.watched else 0.0)
            steps = max(1, int(round(elapsed / self.dt)))
            acting = self.delay.step(self.command)
            plant, guard = self.plant, self.guard
            dt = self._read_dt = elapsed / steps
            for i in range(steps):
                plant.step(guard.torque(mono_s, plant.q, plant.qd, acting, dt,
                                        timed_out=timed_out), dt)
                if i < steps - 1 and not self.encoder.exact:
                    # a drive's encoder samples each period, whatever the host does: its
                    # velocity estimate steps over the stall too (measured() takes the last)
                    self.encoder.measure(plant.q, plant.qd, dt)
            if self.friction_due(k):
                friction_ns = self._last_ns or stamp_ns - self.dt_ns
            self._note_mode(mono_s)
        self._last_ns = stamp_ns
        self.step_k = k
        return friction_ns

    def _note_mode(self, mono_s):
        mode = self.guard.mode
        if mode != self._mode:
            self._mode = mode
            self._changes.append((mono_s, mode, self.guard.safe_why))

    def take_events(self):
        """What the loop recorded since the last call, for the log: (changes, refused), the
        actuators' mode changes oldest first as (mono_s, mode, why: '' when running), and the
        commands refused per reason (a codec's, or 'stale'). Safe to call from another
        thread than the loop's."""
        changes = []
        while self._changes:
            changes.append(self._changes.popleft())
        refused = collections.Counter()
        while self._refused:
            refused[self._refused.popleft()] += 1
        return changes, dict(refused)

    def status(self, mono_s):
        """The core.safety.health.Status of the leg's driver (docs/safety.md)."""
        return self.guard.status(mono_s)

    def diagnostics(self, mono_s):
        why = self.guard.safe_why
        values = {'mode': self.schedule.name + ('' if self.started else ', paused')
                  + (f', SAFE TORQUE ({why})' if why else ''),
                  **self.guard.diagnostics(mono_s), **self.plant.statistics()}
        values['steps'] = self.step_k
        if self.guard.liveness is not None:
            values['commands_not_through_the_controller_manager'] = self.bypassed
        values['estop_step'] = 'n/a' if self.estop_step is None else self.estop_step
        if self.latency.n:
            values['state_to_command_p50_ms'] = 1e3 * self.latency.percentile(50)
            values['state_to_command_p99_ms'] = 1e3 * self.latency.percentile(99)
        return values

"""Loop 1 as the model node runs it: the reference model, ticking on its grid.

Every time is passed in (ns stamps, s on a monotonic clock for the stale-reference watch), so
the tests drive it directly. The node publishes the ticks it returns.
"""
import numpy as np

from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.discrete import extrapolate
from exo_rmrctc.core.loops.restart import Rejoin
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.safety import checks
from exo_rmrctc.core.safety import health

__all__ = ['ModelLoop']


class ModelLoop:
    """Loop 1: the reference model, ticking on its grid (the schedule's: model_rate_ratio base
    periods, or every one for a controller whose model runs at the base rate).

    p : the model_node parameters; model : the controller's LowerLimbModel. A tick uses the
    latest reference moved to the tick time with its own velocity and acceleration; ticks
    missed in real time are stepped in turn, so the model's time never slips. References
    are checked (length, finite, in range, newer than the last); positions outside the
    ranges of motion are clamped to them. In real time, with no valid reference for
    reference_timeout_s, watch() holds the model's last position at rest until references
    return. Both return the ticks to publish: [(tick_ns, ModelSample)].

    on_restart() (a /exo/model_restart request): at the first tick at or after its stamp
    the model restarts from the measured pose and velocity, and rejoins the reference along
    a minimum-jerk blend over rejoin_s (restart.Rejoin), so the leg is led back instead of
    pulled.

    schedule : core.loops.schedule.Schedule; its timeout of reference_timeout_s is the node's
    period for watch() (None in lockstep, where a reference is never late).
    """

    def __init__(self, p, model, schedule):
        self.n = len(p['joints'])
        self.grid = schedule.grid
        self.period_ns = self.grid.period_ns
        self.timeout = schedule.timeout(p['reference_timeout_s'])
        # the controller's loop 1: the reference model (with its mass matrix, which
        # /exo/model_state carries), or for CTC the reference passed on
        self.model = by_name(p['controller']).reference_model(model, p, self.period_ns * 1e-9)
        # load the compiled kernels now, not at the first reference (which resets the model)
        zero = np.zeros(self.n)
        self.model.reset(zero)
        self.model.step(zero, zero, zero)
        self.model.reset(zero)
        checks.warm_up()
        self.lower, self.upper = position_limits()
        self.rejects = checks.Rejects()
        self.next_tick_ns = None
        self.ticks = 0
        self.clamped = 0
        self.last_stamp = None
        self.received = None          # mono s of the last valid reference
        self.holding = None           # the position held while the reference is stale
        self.hold_episodes = 0
        self.rejoin_ns = int(round(p['rejoin_s'] * 1e9))
        self.restart = None           # a pending request (stamp_ns, q, qd)
        self.rejoin = None            # restart.Rejoin of the last restart, while it blends
        self.restarts = 0
        self.restart_rejects = checks.Rejects()
        self.recent = health.Recent()

    @property
    def mode(self):
        if self.holding is not None:
            return 'HOLDING (reference stale)'
        if self.rejoin is not None:
            return 'rejoining the reference'
        return 'running' if self.ticks else 'waiting for the reference'

    def status(self, mono_s):
        """Its core.safety.health.Status (docs/safety.md, "Diagnostic levels", the model
        node's row)."""
        rejected = self.recent.since('rejects', self.rejects.total + self.restart_rejects.total)
        if not self.ticks:
            own = health.Status(health.STALE, 'no reference yet')
        else:
            own = health.input_status('reference', None if self.received is None
                                      else mono_s - self.received, self.holding is not None)
        return health.worst(own, health.Status(health.WARN, f'{rejected} inputs rejected '
                                               'since the last report') if rejected
                            else health.Status(health.OK, ''))

    def set_gains(self, updates):
        self.model.set_gains(**updates)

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
        # writable copies: see checks.StateCheck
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

    def watch(self, now_ns, mono_s):
        """A stale reference (none for the schedule's reference timeout) means holding the
        model's position at rest; the node calls it that often."""
        if self.next_tick_ns is None or mono_s - self.received < self.timeout:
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
                self.rejoin = Rejoin(tick, q, self.rejoin_ns)
            target = self.at(ref, stamp_ns, tick)
            if self.rejoin is not None and self.rejoin.done(tick):
                self.rejoin = None
            if self.rejoin is not None:
                target = self.rejoin.target(tick, *target)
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

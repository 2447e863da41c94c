"""How the graph's time runs, as an object built once from the configuration.

Lockstep (``/**: lockstep: true``): simulation time. The plant publishes /clock and waits for
each step's command, every computation runs on message stamps, and the graph equals the
offline simulator. Real time: the wall clock, asynchronous, as on hardware; inputs can be
late or stop, so watchdogs and timeouts apply.

The loops, the nodes, the recorder and the launcher ask their Schedule what to do where the
two differ (the model ticks a state is answered with, stale inputs, timeouts, the recording
clock, when a run ends) instead of testing a flag in every layer; schedule_from is the one
place that reads it.
"""
import collections

from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.loops.timing import ModelGrid

__all__ = ['Schedule', 'Lockstep', 'RealTime', 'schedule_from', 'LOCKSTEP_TICKS_KEPT',
           'LOCKSTEP_STATES_KEPT', 'WAIT']

# Lockstep: the model ticks the controller keeps at hand, and the states that may wait for
# theirs. In the graph one state waits at a time (the plant waits for each command); a
# replay does not wait, and a controller that lags behind it then takes a run of states
# before the ticks that came between them, or a tick before the last states of the period
# before it. Kept in order, each is still answered with its own step's tick.
LOCKSTEP_TICKS_KEPT = 100         # model periods: one second at 100 Hz
LOCKSTEP_STATES_KEPT = 1000       # base periods: one second at 1 kHz, the topics' depth
WAIT = object()                   # a state's tick is still on its way


class Schedule:
    """What differs between the two ways the graph's time runs; base_period_s and the model's
    rate ratio (its controller's: control.laws.Law.model_ratio) give the tick grid
    (timing.ModelGrid), duration_s the run's length (0: until stopped), clock_ratio the base
    periods between lockstep's /clock messages."""

    name = ''
    recording_clock = ''      # what a recorder logs messages at: 'sim' (/clock) or 'wall'
    publishes_clock = False   # the plant publishes /clock and waits for each command
    controller_start = ''     # the joint controller's first mode (supervisor.Supervisor)
    start_stagger_s = 0.0     # between the plant's start and the trajectory's (launcher)

    def __init__(self, base_period_s, model_ratio, duration_s=0.0, clock_ratio=1):
        self.grid = ModelGrid(base_period_s, model_ratio)
        self.duration_s = float(duration_s)
        self.clock_ratio = int(clock_ratio)

    def reference_ticks_ns(self, clock_ns):
        """Lockstep: the model ticks (ns) of the clock period that starts at clock_ns, whose
        references the trajectory publisher publishes at that /clock, in order: the plant
        waits for each step's command, so a tick's reference must come before its step."""
        end = clock_ns + self.clock_ratio * self.grid.base_ns
        tick = self.grid.next_tick(clock_ns)
        out = []
        while tick < end:
            out.append(tick)
            tick += self.grid.period_ns
        return out

    def max_state_age_ns(self, max_age_s):
        """How old a joint state may be at arrival (0: any age)."""
        raise NotImplementedError

    def timeout(self, seconds):
        """An input timeout of `seconds` (a gap in the states, a stale reference, a command
        that stopped), or None where none applies."""
        raise NotImplementedError

    def ticks(self):
        """The controller's book of model ticks and waiting states."""
        raise NotImplementedError


class Lockstep(Schedule):
    """Simulation time: nothing is late, and time stands still without inputs."""

    name = 'lockstep'
    recording_clock = 'sim'
    publishes_clock = True
    # the first step is plain control, so that the graph equals the offline simulator
    controller_start = 'running'
    # the scenario runs on sim time from the plant's start: a wall-clock wait would only let
    # a host-speed-dependent stretch of it pass unseen
    start_stagger_s = 0.0

    def max_state_age_ns(self, max_age_s):
        return 0

    def timeout(self, seconds):
        return None

    def ticks(self):
        return GridTicks(self.grid)


class RealTime(Schedule):
    """The wall clock: inputs can be late, stop, or arrive next to a moving leg."""

    name = 'realtime'
    recording_clock = 'wall'
    # a controller may start (or restart) next to a moving leg: its first commands ramp in
    controller_start = 'safe'
    # the leg settles under its gravity feed-forward before the reference moves, so that the
    # trajectory's first acceleration step does not meet every node's start-up
    start_stagger_s = 0.5

    def max_state_age_ns(self, max_age_s):
        return int(max_age_s * 1e9)

    def timeout(self, seconds):
        return float(seconds)

    def ticks(self):
        return LatestTick()


def schedule_from(p):
    """The Schedule of a node's (or the shared /**) parameters."""
    cls = Lockstep if p['lockstep'] else RealTime
    return cls(p['base_period_s'], by_name(p['controller']).model_ratio(p), p['duration_s'],
               p['clock_ratio'])


class LatestTick:
    """Real time: each state is answered at once with the newest model tick; a state that
    came before the first tick waits for it, the newest only."""

    def __init__(self):
        self.newest = None
        self.waiting = None

    def add_tick(self, sample, stamp_ns):
        self.newest = sample

    def add_state(self, state):
        """Returns how many waiting states this one pushed out (counted as dropped)."""
        self.waiting = state
        return 0

    def ready(self):
        """(state, sample) to answer now, in order, and how many states were dropped."""
        if self.waiting is None or self.newest is None:
            return [], 0
        state, self.waiting = self.waiting, None
        return [(state, self.newest)], 0


class GridTicks:
    """Lockstep: a state waits, in order, for the model tick its step needs (of
    LOCKSTEP_TICKS_KEPT kept), so one tick can answer several states. A state whose tick
    has passed without it (lost, or older than the ticks kept), or one pushed out of
    LOCKSTEP_STATES_KEPT waiting states, is dropped."""

    def __init__(self, grid):
        self.grid = grid
        self.samples = collections.OrderedDict()     # tick stamp ns -> sample, in order
        self.newest_ns = None
        self.waiting = collections.deque(maxlen=LOCKSTEP_STATES_KEPT)

    @property
    def newest(self):
        return self.samples[self.newest_ns] if self.newest_ns is not None else None

    def add_tick(self, sample, stamp_ns):
        self.samples[stamp_ns] = sample
        self.newest_ns = stamp_ns
        if len(self.samples) > LOCKSTEP_TICKS_KEPT:
            self.samples.popitem(last=False)

    def add_state(self, state):
        pushed = int(len(self.waiting) == self.waiting.maxlen)
        self.waiting.append(state)
        return pushed

    def ready(self):
        out, dropped = [], 0
        while self.waiting and self.newest_ns is not None:
            state = self.waiting[0]
            tick = self.grid.tick_of(state[0])
            if tick in self.samples:
                out.append((self.waiting.popleft(), self.samples[tick]))
            elif tick > self.newest_ns:
                break                      # the tick this step needs is still on its way
            else:
                self.waiting.popleft()
                dropped += 1
        return out, dropped

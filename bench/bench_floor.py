"""The CPU floor of a 1 kHz loop on this host, against the offline simulator's period.

The graph's CPU target is a ratio to the offline simulator, whose compiled loop does a whole
1 ms period (plant, delay, controller, the model every tenth) in one call, back to back. A
real-time loop also pays for sleeping to each deadline and waking (a timer interrupt, a
switch into the thread and out, through the hypervisor on a virtual machine), and the same
work done once per millisecond can cost more per cycle than back to back (whatever runs in
between uses the caches too). This bench measures both, each in a process of its own,
interleaved with the offline loop, --runs times:
- offline: CPU per simulated 1 ms period of the compiled offline simulator (the
  simultaneous scenario on the realistic set with its controller, as `exo-rmrctc run`
  starts the graph and bench_graph.py compares against);
- empty compiled loop: sleeping to absolute deadlines (clock_nanosleep, TIMER_ABSTIME) in a
  numba-compiled loop that never returns to Python: what an implementation in any language
  pays per cycle here before its first instruction of work;
- empty Python loop: the plant's 1 kHz deadline loop (the nodes' DeadlineLoop at the
  plant's SCHED_FIFO 85, no catching up) with nothing to do;
- the loops' cycle: one period of the graph's work without ROS, as one process does it
  (core's plant, controller and model loops, with the codecs of the messages between
  them): back to back; once per period, spinning in between (the work's own CPU, at normal
  priority: the CPU never idles); and in the 1 kHz deadline loop (this one includes the
  wake-up).
Each is printed in us of CPU per cycle and as a ratio to the offline period. Needs root for
SCHED_FIFO (it falls back to normal scheduling and says so).
Usage: python bench/bench_floor.py [--runs 3] [--seconds 10]
"""
import argparse
import ctypes
import multiprocessing
import os
import resource
import statistics
import time

import numba
import numpy as np

from exo_rmrctc.config import graph_files
from exo_rmrctc.core.loops.controller import ControllerLoop
from exo_rmrctc.core.loops.model import ModelLoop
from exo_rmrctc.core.loops.plant import PlantLoop
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io import cdr_fixed
from exo_rmrctc.io import topics

PRIORITY = 85           # the plant's deadline loop
PERIOD_NS = 1_000_000
CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1

_libc = ctypes.CDLL(None, use_errno=True)
_clock_gettime = _libc.clock_gettime
_clock_gettime.argtypes = (ctypes.c_int, ctypes.c_void_p)
_clock_gettime.restype = ctypes.c_int
_clock_nanosleep = _libc.clock_nanosleep
_clock_nanosleep.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
_clock_nanosleep.restype = ctypes.c_int


@numba.njit(nogil=True)
def _sleep_to_deadlines(timespec, cycles, period_ns):
    """Sleep to `cycles` absolute deadlines period_ns apart; timespec: int64 (sec, nsec)."""
    address = timespec.ctypes.data
    _clock_gettime(CLOCK_MONOTONIC, address)
    for _ in range(cycles):
        timespec[1] += period_ns
        if timespec[1] >= 1_000_000_000:
            timespec[1] -= 1_000_000_000
            timespec[0] += 1
        _clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, address, 0)
    return cycles


def _config(lockstep=False):
    return load_config(graph_files(lockstep=lockstep),
                       overrides={'/**': {'scenario': 'simultaneous', 'lockstep': lockstep}})


class LoopsCycle:
    """One real-time period of the plant, controller and model loops, with the codecs of the
    messages between them, as a container runs them (without the bus and the middleware)."""

    def __init__(self):
        config = _config()
        setup = build_setup(config)
        self.trajectory = setup.trajectory
        schedule = schedule_from(config['/**'])
        self.plant = PlantLoop(config['plant_simulator'], setup, schedule)
        self.controller = ControllerLoop(config['joint_controller'], setup, schedule)
        self.model = ModelLoop(config['model_node'], setup.model, schedule)
        n = self.plant.n
        self.ratio = schedule.grid.ratio
        self.states = cdr_fixed.JointStateCodec(self.plant.names)
        self.references = topics.by_name(topics.REFERENCE).codec(n)
        self.ticks = topics.by_name(topics.MODEL_STATE).codec(n)
        self.commands = topics.by_name(topics.COMMANDS).codec(n)
        self.plant.start()

    def __call__(self, k):
        t_ns = k * PERIOD_NS
        t = t_ns * 1e-9
        self.plant.cycle(t_ns, t, k)
        if k % self.ratio == 0:
            q, qd, qdd = self.trajectory.sample_at(t)
            ref, reason = self.references.decode(self.references.encode(t, {
                'position': q, 'velocity': qd, 'acceleration': qdd}))
            ticks, _, _ = self.model.on_reference(ref, t, reason)
            for tick_ns, s in ticks:
                self.controller.on_model(*self.ticks.decode(self.ticks.encode(tick_ns * 1e-9, {
                    'position': s.q, 'velocity': s.qd, 'acceleration': s.qdd,
                    'effort': s.tau, 'mass': s.mass})))
        q, qd = self.plant.measured()
        stamp, names, q, qd, _ = self.states.decode(
            self.states.encode(t_ns, q, qd, self.plant.plant.applied))
        for _stamp, tau in self.controller.on_state(stamp, names, q, qd, t_ns).commands:
            values, reason = self.commands.decode(self.commands.encode(tau))
            self.plant.on_command(values, t_ns, t, reason)


def _realtime():
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
        return f'SCHED_FIFO {PRIORITY}'
    except PermissionError:
        return 'normal'


def _cpu_s():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _compiled_child(seconds, out):
    timespec = np.zeros(2, dtype=np.int64)
    _sleep_to_deadlines(timespec, 1, PERIOD_NS)      # compile outside the measurement
    out['scheduling'] = _realtime()
    cycles = int(seconds * 1e9 / PERIOD_NS)
    c0 = _cpu_s()
    _sleep_to_deadlines(timespec, cycles, PERIOD_NS)
    out['us_per_cycle'] = (_cpu_s() - c0) / cycles * 1e6


def deadline_loop_child(seconds, out, work=None):
    """Run work (default: nothing) in the plant's 1 kHz deadline loop for `seconds`; out
    gets its CPU per cycle, its scheduling and its loop statistics (run it in_child)."""
    from exo_rmrctc.ros.scheduling import DeadlineLoop
    loop = DeadlineLoop(PERIOD_NS * 1e-9, work or (lambda _k: None), catch_up=False,
                        priority=PRIORITY, name='empty' if work is None else 'loops')
    c0, t0 = _cpu_s(), time.monotonic()
    loop.start()
    time.sleep(seconds)
    loop.stop()
    cycles = (time.monotonic() - t0) * 1e9 / PERIOD_NS
    out['scheduling'] = loop.scheduling
    out['us_per_cycle'] = (_cpu_s() - c0) / cycles * 1e6
    out['stats'] = loop.stats.summary()


def _cycle_child(seconds, out):
    cycle = LoopsCycle()
    cycles = int(seconds * 1e9 / PERIOD_NS)
    c0 = _cpu_s()
    for k in range(cycles):
        cycle(k)
    out['back_to_back'] = (_cpu_s() - c0) / cycles * 1e6
    cycle, work = LoopsCycle(), 0.0
    t0 = time.monotonic()
    for k in range(cycles):
        w0 = time.thread_time()
        cycle(k)
        work += time.thread_time() - w0
        while time.monotonic() < t0 + (k + 1) * PERIOD_NS * 1e-9:
            pass
    out['spinning'] = work / cycles * 1e6
    cycle = LoopsCycle()            # the same again, from rest, once per period
    deadline_loop_child(seconds, out, cycle)


def _at_rate_child(seconds, out):
    deadline_loop_child(seconds, out, LoopsCycle())


def loops_at_rate(seconds):
    """us of CPU per cycle of the loops' cycle once per 1 ms period, in a process of its own
    (bench_graph.py compares the graph with it in each run)."""
    return in_child(_at_rate_child, seconds)['us_per_cycle']


def in_child(target, seconds):
    """target(seconds, out) in a process of its own; returns what it put in out."""
    with multiprocessing.Manager() as manager:
        out = manager.dict()
        child = multiprocessing.Process(target=target, args=(seconds, out))
        child.start()
        child.join()
        return dict(out)


def offline_us_per_period(setup, seconds):
    c0 = time.process_time()
    simulate(setup, duration=seconds)
    return (time.process_time() - c0) / (seconds * 1e9 / PERIOD_NS) * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--runs', type=int, default=3)
    ap.add_argument('--seconds', type=float, default=10.0)
    args = ap.parse_args()
    setup = build_setup(_config())
    offline_us_per_period(setup, 1.0)                 # load the compiled kernels
    labels = {'compiled': 'empty compiled loop', 'python': 'empty Python loop',
              'back_to_back': "the loops' cycle, back to back",
              'spinning': "the loops' cycle, once per period, spinning in between",
              'cycle': "the loops' cycle, once per period"}
    rows = {k: [] for k in ('offline', *labels)}
    scheduling = {}
    for run in range(args.runs):
        rows['offline'].append(offline_us_per_period(setup, args.seconds))
        for name, target in (('compiled', _compiled_child), ('python', deadline_loop_child),
                             ('cycle', _cycle_child)):
            out = in_child(target, args.seconds)
            scheduling[name] = out['scheduling']
            rows[name].append(out['us_per_cycle'])
            for extra in ('back_to_back', 'spinning'):
                if extra in out:
                    rows[extra].append(out[extra])
        off = rows['offline'][-1]
        print(f'run {run + 1}: offline {off:.1f} us per period; '
              + '; '.join(f'{labels[k]} {rows[k][-1]:.1f} us ({rows[k][-1] / off:.2f}x)'
                          for k in labels), flush=True)
    print(f'median of {args.runs} interleaved runs of {args.seconds:g} s, us of CPU per 1 ms '
          'cycle (in brackets, the median of the ratios to the offline period):')
    print(f'  offline compiled simulator: {statistics.median(rows["offline"]):.1f} us '
          f'({1e3 / statistics.median(rows["offline"]):.0f} simulated s per CPU s)')
    for k, label in labels.items():
        ratio = statistics.median(r / o for r, o in zip(rows[k], rows['offline']))
        where = f' ({scheduling[k]})' if k in scheduling else ''
        print(f'  {label}{where}: {statistics.median(rows[k]):.1f} us ({ratio:.2f}x)')
    extra = statistics.median(c - b - p for c, b, p in
                              zip(rows['cycle'], rows['back_to_back'], rows['python']))
    print(f"  the loops' cycle once per period costs {extra:.1f} us more than back to back "
          f"plus the empty loop's wake-up")


if __name__ == '__main__':
    main()

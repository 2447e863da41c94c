"""The nodes' own threads: their names, their real-time priority, and the deadline loop."""
import os
import sys
import threading
import time

from exo_rmrctc.core.loops.timing import PeriodStats

__all__ = ['name_os_thread', 'set_realtime_priority', 'DeadlineLoop']


def name_os_thread(name):
    """Give the calling thread `name` (at most 15 bytes) where the OS shows it (`top -H`,
    /proc/<pid>/task/*/comm): in a container every node's threads are otherwise `python`.
    Linux only; elsewhere a no-op."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(15, name.encode()[:15], 0, 0, 0)        # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def set_realtime_priority(priority):
    """SCHED_FIFO `priority` for the calling thread (Linux); 0 leaves it at normal
    scheduling. Returns the policy obtained, as text (a host may refuse it)."""
    if priority <= 0:
        return 'normal (realtime_priority 0)'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (AttributeError, OSError) as exc:
        return f'normal (SCHED_FIFO {priority} refused: {exc})'
    return f'SCHED_FIFO {priority}'


class DeadlineLoop:
    """Calls fn(cycle_index) in its own thread at absolute deadlines t0 + k * period.

    Sleeps until each deadline (no rclpy timer: at 1 kHz its period drifts). A
    cycle that starts late runs at once. With catch_up, up to `max_behind` missed periods are
    run back to back; without it (the plant), any missed deadline is dropped and counted as
    skipped: a stalled emulator must not run several periods of physics while its controller
    cannot answer, which no real leg does.
    """

    def __init__(self, period, fn, catch_up=True, max_behind=5, priority=0, name='deadline'):
        self.period = float(period)
        self.name = name
        self.fn = fn
        self.priority = priority
        self.scheduling = 'normal'
        self.max_behind = max_behind if catch_up else 1
        self.stats = PeriodStats(self.period)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)

    def _run(self):
        name_os_thread(self.name)
        self.scheduling = set_realtime_priority(self.priority)
        clock = time.monotonic
        t0 = clock()
        k = 0
        while not self._stop.is_set():
            deadline = t0 + k * self.period
            now = clock()
            if deadline > now:
                time.sleep(deadline - now)
            elif now - deadline >= self.max_behind * self.period:
                behind = int((now - deadline) / self.period)
                self.stats.skipped += behind
                k += behind
                deadline = t0 + k * self.period
            start = clock()
            try:
                self.fn(k)
            except Exception as exc:   # a loop must never die silently
                print(f'deadline loop: cycle {k} failed: {exc!r}', file=sys.stderr, flush=True)
            self.stats.record(start, deadline, clock())
            k += 1

"""The level of a node's /diagnostics status, decided from its loop's state (docs/safety.md
has the table of every node's states).

The levels are diagnostic_msgs/DiagnosticStatus's, with diagnostic_updater's meaning, so that
rqt_robot_monitor, Foxglove's diagnostics panel and any aggregator show what the text says:
OK (doing its job), WARN (degraded but safe: the safe torque after a timeout, late or
dropped inputs), ERROR (stopped by a fault or an operator: the e-stop, a following-error
fault, a lost heartbeat, a required input lost) and STALE (nothing to report yet: no data
has come). No ROS here: the loops decide, and ros/diagnostics.py publishes.
"""
from dataclasses import dataclass

__all__ = ['OK', 'WARN', 'ERROR', 'STALE', 'LEVEL_NAMES', 'Status', 'worst', 'Recent',
           'periods_status', 'started_status', 'recording_status', 'input_status',
           'own_stall_status', 'MAX_SKIPPED_PER_REPORT', 'LOST_AFTER_S', 'OWN_STALL_S']

# diagnostic_msgs/DiagnosticStatus: OK=0, WARN=1, ERROR=2, STALE=3
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}
# cycles a deadline loop may skip between two reports (1 s) before it warns: one stall of a
# few periods on a loaded host is normal; more means the host cannot hold the rate
MAX_SKIPPED_PER_REPORT = 10
# s: an input that timed out is a WARN (the safe torque, a held model: the graph rides
# through a stall of the host); gone this long, longer than any stall that the graph rides
# through, it is lost (its node has died or hangs): an ERROR
LOST_AFTER_S = 1.0
# s beyond their period by which a node's reports may come apart before it says that its own
# process did not run (stopped, or not scheduled by a starved host): what it reports lost
# over that time then waited for it rather than stopped
OWN_STALL_S = 1.0
# how bad each level is when statuses combine: STALE (no data) is below a real problem
_RANK = {OK: 0, STALE: 1, WARN: 2, ERROR: 3}


@dataclass(frozen=True)
class Status:
    """A level (OK, WARN, ERROR, STALE) and why."""

    level: int
    message: str


def worst(*statuses):
    """The worst of several statuses (ERROR > WARN > STALE > OK); their messages joined when
    several share that level."""
    top = max(statuses, key=lambda s: _RANK[s.level])
    same = [s.message for s in statuses if s.level == top.level and s.message]
    return Status(top.level, '; '.join(same))


class Recent:
    """What a running count did since the last report: `since(key, total)` is the increase
    of `total` since the previous call with that key (the whole total at the first)."""

    def __init__(self):
        self._last = {}

    def since(self, key, total):
        before = self._last.get(key, 0)
        self._last[key] = total
        return total - before


def periods_status(stats, recent, what='cycles'):
    """WARN when a deadline loop (core.loops.timing.PeriodStats) skipped more than
    MAX_SKIPPED_PER_REPORT cycles since the last report, else OK."""
    skipped = recent.since('skipped', stats.skipped)
    if skipped > MAX_SKIPPED_PER_REPORT:
        return Status(WARN, f'{skipped} {what} skipped since the last report')
    return Status(OK, '')


def input_status(what, age_s, timed_out):
    """An input that timed out (safe torque or a hold): WARN, or ERROR once it has been away
    LOST_AFTER_S (age_s: since its last valid message, None for never)."""
    if not timed_out:
        return Status(OK, '')
    if age_s is None:
        return Status(WARN, f'{what} timed out')
    if age_s >= LOST_AFTER_S:
        return Status(ERROR, f'{what} lost ({age_s:.1f} s)')
    return Status(WARN, f'{what} timed out ({age_s:.2f} s)')


def own_stall_status(gap_s, period_s):
    """A node whose reports came gap_s apart instead of every period_s: ERROR when they were
    late by more than OWN_STALL_S (its own process did not run: the right party to name
    beside the inputs it then found lost), else OK; gap_s None (the first report) is OK."""
    late = None if gap_s is None else gap_s - period_s
    if late is None or late <= OWN_STALL_S:
        return Status(OK, '')
    return Status(ERROR, f'this process did not run for {late:.1f} s')


def started_status(started, waiting_for):
    """A node that waits to be started: STALE until it is, then OK."""
    return Status(OK, '') if started else Status(STALE, f'waiting for {waiting_for}')


def recording_status(received, lost_recently):
    """A recorder: STALE before its first message, WARN when messages were lost since the
    last report, else OK."""
    if not received:
        return Status(STALE, 'no message yet')
    if lost_recently:
        return Status(WARN, f'{lost_recently} messages lost since the last report')
    return Status(OK, '')

"""Progress of the long analyses (a gain check or design takes a minute or two), told to
whoever asked for it.

The sweeps deep in core/tuning report through the sink of the current context instead of a
callback threaded through every layer between them and the command that wants to show it:
`with reporting(sink):` around the work, and `task(label, total)` inside each sweep. Without a
sink, task() costs one context lookup.
"""
from contextlib import contextmanager
import contextvars

__all__ = ['reporting', 'task']

_SINK = contextvars.ContextVar('exo_rmrctc_tuning_progress', default=None)


@contextmanager
def reporting(sink):
    """Send the progress of the sweeps run inside the block to sink(label, done, total): done
    of total cases of the sweep called label, at its start (done 0) and after each case."""
    token = _SINK.set(sink)
    try:
        yield sink
    finally:
        _SINK.reset(token)


def _quiet(_done=None):
    return None


def task(label, total):
    """A callable advance(done) for a sweep of total cases, reporting to the context's sink
    (nothing without one); the sweep's start is reported here."""
    sink = _SINK.get()
    if sink is None:
        return _quiet
    sink(label, 0, total)
    return lambda done: sink(label, done, total)

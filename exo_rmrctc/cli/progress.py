"""A long command's progress on stderr, for the sweeps that report it
(core/tuning/progress.py): which sweep runs, how far it is and for how long the command has
worked.

On a terminal the line is redrawn in place; into a file or a pipe (a CI log) a line is written
at most every LOG_INTERVAL_S, so that the log shows the command alive without a line per case.
"""
import sys
import time

__all__ = ['ProgressLine', 'TERMINAL_INTERVAL_S', 'LOG_INTERVAL_S']

# s between two redraws on a terminal, and between two lines in a log
TERMINAL_INTERVAL_S = 0.2
LOG_INTERVAL_S = 10.0


class ProgressLine:
    """A sink for core.tuning.progress.reporting: `prefix: <sweep> <done>/<total> cases
    (<elapsed> s)`. stream : a text stream (stderr by default); clock : seconds (tests give
    their own)."""

    def __init__(self, prefix, stream=None, clock=time.monotonic):
        self.prefix, self.stream, self.clock = prefix, stream or sys.stderr, clock
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.start = clock()
        self.shown = None            # the time of the last line, None before the first
        self.pending = False         # a redrawn line not yet ended with a newline

    def __call__(self, label, done, total):
        now = self.clock()
        interval = TERMINAL_INTERVAL_S if self.tty else LOG_INTERVAL_S
        if self.shown is not None and now - self.shown < interval:
            return
        self.shown = now
        text = f'{self.prefix}: {label} {done}/{total} cases ({now - self.start:.0f} s)'
        if self.tty:
            self.stream.write(f'\r\033[K{text}')
            self.pending = True
        else:
            self.stream.write(text + '\n')
        self.stream.flush()

    def close(self):
        """End the redrawn line, so that what the command prints next starts a line."""
        if self.pending:
            self.stream.write('\r\033[K')
            self.stream.flush()
            self.pending = False

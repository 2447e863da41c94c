"""A run from a bag, read in windows of rows: RunWindows streams a bag of any length in memory
bounded by its window, and read_run is all of its windows in one RunResult.

The plant's /joint_states stamps are the time base. Row k takes the command computed from
state k: in a lockstep recording or an offline run (one command per state, in order) the k-th
command; otherwise the first command logged at or after the state's stamp and before the next
state's. It takes the latest sample of each topic of RESULT_TOPICS at or before the stamp; a
topic sampled as 'motion' (the reference, the model's ticks) is moved to the stamp with its
velocity and acceleration, as the joint controller does, but never across a gap in its stream:
a row whose latest sample is older than GAP_PERIODS of the stream's own period (the median
over the window) has none (NaN; counted in meta['rows_without_fresh_reference']). Messages
the nodes would drop (the contract's checks, stamps that do not move forward) are left out
and counted in meta['dropped_messages']. Joints are matched by name: the leg's seven when a
driver's states carry more (joint_state_broadcaster publishes every joint). meta['recording']
holds each topic's coverage from the recorder's counts, where the bag has them.
"""
from collections import deque

import numpy as np

from exo_rmrctc.core.discrete import extrapolate
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.result import FIELDS
from exo_rmrctc.core.result import RunResult
from exo_rmrctc.core.safety import checks
from exo_rmrctc.io import cdr
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_bag import PLANT_STATE_READ
from exo_rmrctc.io.run_bag import run_metadata
from exo_rmrctc.io.topics import by_name
from exo_rmrctc.io.topics import COMMANDS
from exo_rmrctc.io.topics import joint_state_codec
from exo_rmrctc.io.topics import JOINT_STATES
from exo_rmrctc.io.topics import RESULT_TOPICS

__all__ = ['read_run', 'RunWindows', 'GAP_PERIODS', 'WINDOW_ROWS', 'LAG_NS']

# A reference or model sample older than this many periods of its stream is a gap: no row
# is compared against its extrapolation.
GAP_PERIODS = 1.5
# Rows per window: 20 s of a 1 kHz run, whose decoded messages and RunResult take some tens
# of MB (bench/bench_report_memory.py prints the peak against the bag's length).
WINDOW_ROWS = 20000
# A window is closed once the states read reach this far (ns of their stamps) past its last
# row: the messages it takes (a command logged after its state, a sample stamped before the
# row but logged later) are in the bag's log-time order within this of the row.
LAG_NS = 2_000_000_000
# States checked at once (_check): numpy's checks cost per call, not per row.
_CHECKED_TOGETHER = 1000


def read_run(path):
    """The whole run of a bag as one RunResult (the module's docstring says what each row
    holds). Its memory grows with the run; RunWindows reads it in bounded memory."""
    windows = RunWindows(path)
    parts = list(windows)
    if len(parts) == 1:
        result = parts[0]
    else:
        result = RunResult(np.concatenate([p.t for p in parts]), tuple(windows.names),
                           meta={}, **{f: np.concatenate([getattr(p, f) for p in parts])
                                       for f in FIELDS})
    result.meta = windows.meta
    return result


class RunWindows:
    """Iterate a bag's run as RunResults of at most window_rows (default WINDOW_ROWS)
    consecutive rows each, their t on the whole run's time base (s from its first row). lag_ns:
    how far past a window the states read must reach before it is handed out (LAG_NS). Once
    an iteration is done, meta is the run's (read_run's), names its joints and rows their
    count. ValueError when the bag holds no valid /joint_states."""

    def __init__(self, path, window_rows=None, lag_ns=LAG_NS):
        window_rows = WINDOW_ROWS if window_rows is None else window_rows
        if not window_rows >= 1:
            raise ValueError(f'window_rows must be >= 1 (window_rows: {window_rows})')
        self.path = path
        self.window_rows = int(window_rows)
        self.lag_ns = int(lag_ns)
        meta, self.recording = run_metadata(path)
        self.meta = dict(meta)
        self.by_count = self.recording.get('clock') in ('sim', 'offline')
        self.names = None
        self.rows = 0

    def __iter__(self):
        self.rows, self.t0_ns, self.dropped, self.stale = 0, None, 0, 0
        self._states = []                     # (stamp ns, q, qd, effort), from the next row
        self._unchecked = []                  # states taken, not yet checked
        self._commands = deque()              # (row by_count, else log ns; values)
        self._commanded = 0                   # by_count: the valid commands so far
        self._last_stamp = None               # the stamp of the last row handed out
        self._samples = {t.name: [] for t in RESULT_TOPICS}
        self._raw = []                        # (topic, log ns, data) before the joints are known
        self._codecs = None
        wanted = [JOINT_STATES, COMMANDS] + [t.name for t in RESULT_TOPICS]
        for topic, _type, log_ns, _pub, data in read_messages(self.path, topics=wanted):
            if topic == JOINT_STATES:
                self._take_state(data)
            elif self._codecs is None:
                self._raw.append((topic, log_ns, data))
            else:
                self._take(topic, log_ns, data)
            while self._closes():
                yield self._window(self.window_rows)
        self._check()
        if self.t0_ns is None:
            raise ValueError(f'{self.path}: no valid /joint_states messages')
        while self._states:
            yield self._window(min(self.window_rows, len(self._states)))
        self.meta.setdefault('plant_state', PLANT_STATE_READ)
        self.meta.update({'t0_ns': int(self.t0_ns), 'bag': str(self.path),
                          'dropped_messages': self.dropped,
                          'recording_clock': self.recording.get('clock', 'offline'),
                          'rows_without_fresh_reference': self.stale,
                          'recording': _coverage(self.recording)})

    def _closes(self):
        """Whether the next window is complete: the states read reach lag_ns past it."""
        states, n = self._states, self.window_rows
        return len(states) > n and states[-1][0] - states[n][0] >= self.lag_ns

    # -- taking messages ---------------------------------------------------------------------

    def _take_state(self, data):
        """A /joint_states message, kept if the joint controller would accept it: the first
        valid message's names (the leg's joint order where they are the leg's), then _check's
        rules, checked for many states at once."""
        try:
            if self._codecs is None:
                stamp, msg_names, pos, vel, eff = cdr.decode_joint_state(data)
                if len(msg_names) and len(pos) == len(msg_names):
                    leg = checks.match_names(JOINT_NAMES, msg_names) is not None
                    self._know(list(JOINT_NAMES) if leg else list(msg_names))
            else:
                stamp, msg_names, pos, vel, eff = self._codecs[JOINT_STATES].decode(data)
        except cdr.MALFORMED:
            self.dropped += 1
            return
        # what the joint controller would drop is not part of the run: a bag may hold garbage
        # that was injected into the graph (test/processes/test_faults.py)
        if self._codecs is None:
            self.dropped += 1
            return
        if msg_names is not None:         # not the codec's layout: match the names
            order = checks.match_names(self.names, msg_names)
            if order is None or not (len(pos) == len(vel) == len(eff) == len(msg_names)):
                self.dropped += 1
                return
            pos, vel, eff = pos[order], vel[order], eff[order]
        self._unchecked.append((stamp, pos, vel, eff))
        if len(self._unchecked) >= _CHECKED_TOGETHER:
            self._check()

    def _check(self):
        """Keep the states taken since the last check that are finite and in range
        (checks.check_values' bounds), each stamped after the last kept one."""
        unchecked, self._unchecked = self._unchecked, []
        if not unchecked:
            return
        q = np.array([s[1] for s in unchecked])
        qd = np.array([s[2] for s in unchecked])
        good = (np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1)
                & (np.abs(q) <= checks.MAX_POSITION).all(axis=1)
                & (np.abs(qd) <= checks.MAX_VELOCITY).all(axis=1))
        states = self._states
        last = states[-1][0] if states else self._last_stamp
        for state, ok in zip(unchecked, good):
            if ok and (last is None or state[0] > last):
                states.append(state)
                last = state[0]
            else:
                self.dropped += 1
        if self.t0_ns is None and states:
            self.t0_ns = states[0][0]

    def _know(self, names):
        """The run's joints are known: build the codecs and decode what waited for them."""
        self.names = names
        n_j = len(names)
        self._codecs = {JOINT_STATES: joint_state_codec(names),
                        COMMANDS: by_name(COMMANDS).codec(n_j)}
        self._codecs.update({t.name: t.codec(n_j) for t in RESULT_TOPICS})
        raw, self._raw = self._raw, []
        for topic, log_ns, data in raw:
            self._take(topic, log_ns, data)

    def _take(self, topic, log_ns, data):
        if topic == COMMANDS:
            values, reason = self._codecs[COMMANDS].decode(data)
            if reason is not None:
                self.dropped += 1
            else:
                self._commands.append((self._commanded if self.by_count else log_ns, values))
                self._commanded += 1
            return
        sample, reason = self._codecs[topic].decode(data)
        samples = self._samples[topic]
        if reason is None and (not samples or sample.t > samples[-1][1].t):
            samples.append((_ns(sample.t), sample))
        else:
            self.dropped += 1

    # -- handing out windows -----------------------------------------------------------------

    def _window(self, n):
        """The RunResult of the next n rows, and the buffers trimmed to what later rows need."""
        states, self._states = self._states[:n], self._states[n:]
        t_ns = np.array([s[0] for s in states], dtype=np.int64)
        result = RunResult.allocate((t_ns - self.t0_ns) / 1e9, self.names)
        result.meta = self.meta               # the run's: complete once the iteration is
        result.q[:] = [s[1] for s in states]
        result.qd[:] = [s[2] for s in states]
        # the effort a state carries is the torque applied over the period before it
        applied = [s[3] for s in states[1:]] + ([self._states[0][3]] if self._states else [])
        if applied:
            result.tau_applied[:len(applied)] = applied
        next_ns = self._states[0][0] if self._states else None
        self._fill_commands(result, t_ns, next_ns)
        stale = np.zeros(n, dtype=bool)
        for topic in RESULT_TOPICS:
            stale |= self._fill_stamped(result, topic, t_ns)
        self.stale += int(stale.sum())
        self._last_stamp = int(t_ns[-1])
        self.rows += n
        return result

    def _fill_commands(self, result, t_ns, next_ns):
        """Each row's command (the module's docstring says which)."""
        commands = self._commands
        # by count, row r takes the r-th command; else commands logged before this window's
        # first row answer none of its rows
        first = self.rows if self.by_count else t_ns[0]
        while commands and commands[0][0] < first:
            commands.popleft()
        if self.by_count:
            while commands and commands[0][0] < self.rows + len(t_ns):
                k, values = commands.popleft()
                result.tau_cmd[k - self.rows] = values
            return
        if not commands:
            return
        c_t = np.array([c[0] for c in commands], dtype=np.int64)
        idx = np.searchsorted(c_t, t_ns, side='left')
        ok = idx < len(commands)
        bounds = np.append(t_ns[1:], np.iinfo(np.int64).max if next_ns is None else next_ns)
        upper = np.searchsorted(c_t, bounds, side='left')
        if next_ns is None:
            ok[:-1] &= idx[:-1] < upper[:-1]
        else:
            ok &= idx < upper
        values = np.array([c[1] for c in commands])
        result.tau_cmd[ok] = values[idx[ok]]

    def _fill_stamped(self, result, topic, t_ns):
        """Fill the RunResult fields of one topic at the rows' stamps from its latest sample
        and keep only the samples later rows can take; returns the rows that a 'motion'
        topic's stream left without a fresh sample."""
        samples = self._samples[topic.name]
        stale = np.zeros(len(t_ns), dtype=bool)
        if not samples:
            return stale
        s_t = np.array([s[0] for s in samples], dtype=np.int64)
        idx = np.searchsorted(s_t, t_ns, side='right') - 1
        ok = idx >= 0
        motion = topic.sampled == 'motion'
        if motion and len(s_t) > 1:
            fresh = t_ns - s_t[np.maximum(idx, 0)] <= GAP_PERIODS * np.median(np.diff(s_t))
            stale = ok & ~fresh
            ok &= fresh
        if ok.any():
            blocks = {f.name: np.array([s[1][f.name] for s in samples])[idx[ok]]
                      for f in topic.fields if f.result}
            if motion:
                dt = ((t_ns[ok] - s_t[idx[ok]]) / 1e9)[:, None]
                blocks['position'], blocks['velocity'] = extrapolate(
                    blocks['position'], blocks['velocity'], blocks['acceleration'], dt)
            for f in topic.fields:
                if f.result:
                    getattr(result, f.result)[ok] = blocks[f.name]
        # the latest sample at or before the last row is the first a later row can take
        del samples[:max(int(idx[-1]), 0)]
        return stale


def _ns(t):
    return int(round(float(t) * 1e9))


def _coverage(recording):
    """{topic: {received, lost, coverage}} from the recorder's counts ('received T', 'lost T')."""
    out = {}
    for key, value in recording.items():
        if not key.startswith('received '):
            continue
        topic = key[len('received '):]
        received = int(value)
        lost = recording.get(f'lost {topic}', 'n/a')
        if str(lost).isdigit() and received + int(lost):
            share = f'{100.0 * received / (received + int(lost)):.2f} %'
        else:
            share = f'lost: {lost}'
        out[topic] = {'received': received, 'lost': lost, 'coverage': share}
    return out

"""`exo-rmrctc report BAG`: summary.json, figures and loop statistics from any bag."""
import json
import pathlib

from exo_rmrctc.analysis.envelope import Envelope
from exo_rmrctc.analysis.metrics import RunSummary
from exo_rmrctc.analysis.metrics import write_summary
from exo_rmrctc.analysis.plots import figures
from exo_rmrctc.io import cdr
from exo_rmrctc.io.bag_reader import message_count
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_reader import RunWindows
from exo_rmrctc.io.topics import DIAGNOSTICS
from exo_rmrctc.io.topics import JOINT_STATES

__all__ = ['report', 'last_diagnostics', 'statuses']


def _statuses(bag):
    """(log time ns, level, node name, message, values) of every /diagnostics status in a bag,
    in order (a message that does not decode is skipped)."""
    for _topic, _type, log_ns, _pub, data in read_messages(bag, topics=[DIAGNOSTICS]):
        try:
            _stamp, found = cdr.decode_diagnostic_array(data)
        except cdr.MALFORMED:
            continue
        for level, name, message, _hardware_id, values in found:
            yield log_ns, level, name, message, values


def last_diagnostics(bag):
    """{node name: {key: value}} from the last /diagnostics message of each node in a bag."""
    return {name: dict(values) for _log, _level, name, _message, values in _statuses(bag)}


def statuses(bag):
    """Every /diagnostics status in a bag, in order: (log time ns, node name, level name
    (OK, WARN, ERROR, STALE), message)."""
    from exo_rmrctc.core.safety.health import LEVEL_NAMES
    return [(log_ns, name, LEVEL_NAMES.get(level, str(level)), message)
            for log_ns, level, name, message, _values in _statuses(bag)]


def report(bag, out_dir, with_figures=True, run=None, damage=''):
    """Write summary.json (+ diagnostics.json, figures) for a bag; returns (summary, diag).
    run: the launcher's account of the run (whether it failed, and its crashes); damage: the
    bag's io.bag_reader.Damage line ('' for a whole bag), kept in the summary as "bag".

    The bag is read window by window (io.run_reader.RunWindows): the memory it takes is the
    window's, the figures' Envelope and the largest 1 % of the torque steps (the 99th
    percentile's), whatever the bag's length."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    windows = RunWindows(bag)
    totals = drawn = None
    for part in windows:
        if totals is None:
            totals = RunSummary(windows.names, message_count(bag, JOINT_STATES))
            drawn = Envelope(windows.names) if with_figures else None
        totals.add(part)
        if drawn is not None:
            drawn.add(part)
    data = totals.summary(windows.meta)
    if run is not None:
        data['run'] = run
    data['bag'] = {'whole': not damage, 'damage': damage}
    write_summary(data, out / 'summary.json')
    diag = last_diagnostics(bag)
    if diag:
        (out / 'diagnostics.json').write_text(json.dumps(diag, indent=2))
    if drawn is not None:
        figures(drawn.drawn(windows.meta), out)
    return data, diag

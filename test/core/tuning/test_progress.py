"""The long sweeps tell their progress to the context's sink, and nothing without one."""
import numpy as np

from exo_rmrctc.core.tuning import progress
from exo_rmrctc.core.tuning import stability


def _inverse_inertias(count):
    rng = np.random.default_rng(0)
    return [np.linalg.inv(np.diag(rng.uniform(0.05, 1.0, 7))) for _ in range(count)]


def _sweep(label):
    return stability.coupled_worst(np.full(7, 400.0), np.zeros(7), np.full(7, 40.0),
                                   _inverse_inertias(5), 1e-3, range(2), label=label)


def test_a_labelled_sweep_reports_each_case_to_the_sink_it_runs_under():
    seen = []
    with progress.reporting(lambda *report: seen.append(report)):
        worst = _sweep('the sweep')
    assert seen == [('the sweep', done, 5) for done in range(6)]
    assert worst.radius == _sweep('').radius          # reporting changes nothing computed


def test_without_a_sink_or_a_label_nothing_is_reported():
    seen = []
    _sweep('the sweep')                                # no sink
    with progress.reporting(lambda *report: seen.append(report)):
        _sweep('')                                     # no label
    assert seen == []

"""What a figure draws of a long run: its rows, or each bucket's extremes."""
import numpy as np
import pytest

from exo_rmrctc.analysis.envelope import Envelope
from exo_rmrctc.core.result import FIELDS
from exo_rmrctc.core.result import RunResult

NAMES = ('a', 'b', 'c')


def _run(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    run = RunResult.allocate(t, NAMES)
    for f in FIELDS:
        getattr(run, f)[:] = rng.normal(size=(n, len(NAMES)))
    run.q[n // 3, 1] = 50.0                      # a spike that must be drawn
    run.tau_model[:] = np.nan                    # a series the run does not have
    return run


def _parts(run, size):
    for a in range(0, len(run.t), size):
        yield RunResult(run.t[a:a + size], run.joint_names, meta={},
                        **{f: getattr(run, f)[a:a + size] for f in FIELDS})


def test_a_run_within_the_limit_is_drawn_row_by_row():
    run = _run(1000)
    envelope = Envelope(NAMES, limit=1000)
    for part in _parts(run, 77):
        envelope.add(part)
    drawn = envelope.drawn()
    np.testing.assert_array_equal(drawn.t, run.t)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(drawn, f), getattr(run, f), err_msg=f)
    np.testing.assert_array_equal(drawn.error, run.error)
    np.testing.assert_array_equal(drawn.pose_q, run.q)


@pytest.mark.parametrize('n, size', [(10_000, 333), (12_345, 1), (9_999, 5000)])
def test_a_longer_run_is_drawn_from_its_buckets_extremes(n, size):
    run = _run(n)
    envelope = Envelope(NAMES, derived={'sum': lambda r: r.q.sum(axis=1)}, limit=64)
    for part in _parts(run, size):
        envelope.add(part)
    drawn = envelope.drawn()
    assert 64 <= len(drawn.t) <= 2 * 65 and np.all(np.diff(drawn.t) >= 0)
    assert drawn.t[0] == run.t[0] and drawn.t[-1] == run.t[-1]
    for f in ('q', 'tau_cmd'):
        np.testing.assert_array_equal(getattr(drawn, f).max(axis=0), getattr(run, f).max(axis=0))
        np.testing.assert_array_equal(getattr(drawn, f).min(axis=0), getattr(run, f).min(axis=0))
    assert np.isnan(drawn.tau_model).all()
    # the error's own extremes, not those of q less those of q_ref
    np.testing.assert_array_equal(drawn.error.max(axis=0), run.error.max(axis=0))
    assert drawn.derived['sum'].max() == run.q.sum(axis=1).max()
    # every pose is a row of the run
    rows = np.searchsorted(run.t, drawn.pose_t)
    np.testing.assert_array_equal(drawn.pose_q, run.q[rows])


def test_a_limit_under_two_buckets_is_refused():
    with pytest.raises(ValueError, match=r'limit must be >= 2 buckets \(limit: 1\)'):
        Envelope(NAMES, limit=1)

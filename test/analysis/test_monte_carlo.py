"""The Monte Carlo robustness mode: records as they come, resumable, local or on Dask."""
import json

import numpy as np
import pytest

from exo_rmrctc.analysis import monte_carlo
from exo_rmrctc.core.model.kinematics import JOINT_NAMES

SHORT = 0.3      # s of each scenario: enough to exercise every factor, cheap


def _lines(path):
    return path.read_text().splitlines()


def test_samples_are_reproducible_and_span_the_ranges():
    a = [monte_carlo.mc_parameters(0, i) for i in range(200)]
    assert a == [monte_carlo.mc_parameters(0, i) for i in range(200)]
    assert a != [monte_carlo.mc_parameters(1, i) for i in range(200)]
    for name, (lo, hi) in monte_carlo.MC_RANGES.items():
        values = np.array([s[name] for s in a])
        assert values.min() >= lo and values.max() <= hi, name
        assert values.max() - values.min() > 0.8 * (hi - lo), name
    assert {s['delay_periods'] for s in a} == {1, 2, 3}


@pytest.mark.slow
def test_monte_carlo_writes_as_it_goes_and_resumes(tmp_path):
    out = tmp_path / 'mc.jsonl'
    first = monte_carlo.monte_carlo(out, 2, processes=2, progress=False, duration=SHORT)
    lines = _lines(out)
    assert json.loads(lines[0])['header']['seed'] == 0 and len(lines) == 3
    # an interrupted run: a torn last line is dropped, the complete ones kept, the rest run
    with open(out, 'a') as f:
        f.write('{"sample": 7, "fact')
    records = monte_carlo.monte_carlo(out, 4, processes=2, progress=False, duration=SHORT)
    after = _lines(out)
    assert after[:3] == lines and len(after) == 5
    assert sorted(records) == [0, 1, 2, 3]
    assert records[0] == first[0] and records[1] == first[1]
    for record in records.values():
        assert record['factors'] == monte_carlo.mc_parameters(0, record['sample'])
        for scenario in monte_carlo.SCENARIOS:
            errors = record['scenarios'][scenario]
            assert len(errors['max_abs_error_deg']) == len(JOINT_NAMES)
            assert all(np.isfinite(errors['bound_deg']))
    # the same folder for another study is refused, not mixed
    with pytest.raises(ValueError, match='another Monte Carlo'):
        monte_carlo.monte_carlo(out, 4, seed=1, processes=1, progress=False, duration=SHORT)
    text = monte_carlo.mc_summary(records, JOINT_NAMES)
    # an error table and a torque table per scenario; runs of SHORT s have no torque figures
    assert text.count('\n| hip_rotation |') == 2 * 2 and 'over 4 samples' in text
    assert text.count('| hip_rotation | none | none | none | none | none | none |') == 2


@pytest.mark.slow
def test_monte_carlo_on_a_dask_cluster_equals_local_processes(tmp_path):
    distributed = pytest.importorskip('distributed')
    local = monte_carlo.monte_carlo(tmp_path / 'local.jsonl', 3, processes=2, progress=False,
                                   duration=SHORT)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = monte_carlo.monte_carlo(tmp_path / 'dask.jsonl', 3,
                                        scheduler=cluster.scheduler_address, progress=False,
                                        duration=SHORT)
    assert remote == local

import json

import numpy as np
import pytest

from exo_rmrctc.analysis import robustness
from exo_rmrctc.analysis.metrics import summary
from exo_rmrctc.analysis.plots import figures
from exo_rmrctc.analysis.plots import histograms
from exo_rmrctc.cli import main
from exo_rmrctc.core import simulator
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate


@pytest.fixture(scope='module')
def run():
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    return simulate(setup, 'rmrctc', duration=0.5)


def test_summary_fields(run):
    data = summary(run)
    assert data['scenario'] == 'simultaneous' and data['controller'] == 'rmrctc'
    for name in run.joint_names:
        row = data['joints'][name]
        assert set(row) == {'max_abs_error_deg', 'rms_error_deg', 'peak_torque_nm',
                            'peak_friction_nm', 'max_torque_step_nm', 'p99_torque_step_nm',
                            'torque_hf_rms_nm'}
        assert 0 <= row['rms_error_deg'] <= row['max_abs_error_deg']
    j = run.joint_names.index('hip_flexion')
    assert data['joints']['hip_flexion']['peak_torque_nm'] == pytest.approx(
        np.abs(run.tau_cmd[:, j]).max())
    json.dumps(data)


def test_figures_come_from_the_result_alone(tmp_path, run, monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError('figures must not simulate')
    monkeypatch.setattr(simulator, 'simulate', forbidden)
    paths = figures(run, tmp_path)
    assert {p.name for p in paths} == {'tracking.png', 'error.png', 'torque.png',
                                       'friction.png'}
    for p in paths:
        assert p.stat().st_size > 10_000 and p.read_bytes()[:4] == b'\x89PNG'


def test_a_report_read_window_by_window_has_the_figures_of_the_run_read_whole(tmp_path,
                                                                          monkeypatch):
    from exo_rmrctc.analysis import envelope
    from exo_rmrctc.analysis.report import report
    from exo_rmrctc.io import run_reader
    from exo_rmrctc.io.run_bag import write_run
    # long enough for the torque's figures (after the first 0.5 s)
    run = simulate(build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}})),
                   'rmrctc', duration=1.2)
    write_run(run, tmp_path / 'run.mcap')
    whole = summary(run_reader.read_run(tmp_path / 'run.mcap'))
    monkeypatch.setattr(run_reader, 'WINDOW_ROWS', 37)
    monkeypatch.setattr(envelope, 'BUCKETS', 16)
    data, _diag = report(tmp_path / 'run.mcap', tmp_path / 'report')
    assert data['samples'] == whole['samples'] == len(run.t)
    for name in run.joint_names:
        for key, value in whole['joints'][name].items():
            assert value is not None
            assert data['joints'][name][key] == pytest.approx(value, rel=1e-12), (name, key)
    assert data['bag'] == {'whole': True, 'damage': ''}
    assert json.loads((tmp_path / 'report' / 'summary.json').read_text()) == data
    assert (tmp_path / 'report' / 'error.png').stat().st_size > 10_000


def test_simulate_command_writes_bag_summary_and_figures(tmp_path, capsys):
    out = tmp_path / 'sim'
    assert main(['simulate', '--scenario', 'simultaneous', '--duration', '0.5', '--out',
                 str(out), '--payload-kg', '1', '--omega-brk', '0.01']) == 0
    for name in ('run.mcap', 'summary.json', 'tracking.png', 'error.png', 'torque.png',
                 'friction.png'):
        assert (out / name).is_file(), name
    data = json.loads((out / 'summary.json').read_text())
    assert data['meta']['friction_omega_brk'] == 0.01
    assert '1 kg at the foot' in data['meta']['plant_subject']
    printed = capsys.readouterr().out
    assert 'hip_flexion' in printed and 'p99 step' in printed
    assert 'after the first 0.5 s' in printed


@pytest.mark.slow
def test_robustness_study_on_two_processes(tmp_path):
    # every sweep of the study on both scenarios, two cases each, from the ideal set
    keep = ('150 lb', '200 lb', '50 in', '75 in', '0 kg', '5 kg', 'x0.5', 'x1.5', '1 periods',
            '4 periods')
    cases = [c for c in robustness.sweep_cases() if c[1] in keep]
    study = robustness.run_study(processes=2, progress=False, cases=cases)
    assert study.scenarios == robustness.SCENARIOS
    for scenario in robustness.SCENARIOS:
        assert {s: len(v) for s, v in study.errors[scenario].items()} == {
            s: 2 for s in robustness.SWEEPS}
        for sweep in robustness.SWEEPS:
            med, std, bound = study.stats(scenario, sweep)
            np.testing.assert_allclose(bound, np.abs(med) + 3 * std)
            assert np.all(std > 0)
    # each case changed its factor only: the delay sweep's plant is the base plant
    delays = study.errors['simultaneous']['delay']
    assert not np.array_equal(delays['1 periods'], delays['4 periods'])
    md = study.table_markdown()
    assert md.count('\n| ') == 2 * (1 + 7)
    assert md.count('(over)') == sum(
        int(b > p) for sc in robustness.SCENARIOS for sw, paper in
        robustness.PAPER_TABLE7_BOUND_DEG.items()
        for b, p in zip(study.stats(sc, sw)[2], paper))
    assert study.table_csv().count('\n') == 1 + 2 * 5 * 7
    assert all(p.stat().st_size > 10_000 for p in histograms(study, tmp_path))

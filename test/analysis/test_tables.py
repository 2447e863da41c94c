"""The torque figures where a user looks: the comparison, the grid and the Monte Carlo tables,
on made-up figures."""
import numpy as np

from exo_rmrctc.analysis import grid
from exo_rmrctc.analysis import monte_carlo
from exo_rmrctc.analysis.metrics import TORQUE_KEYS
from exo_rmrctc.analysis.paper_comparison import markdown
from exo_rmrctc.core.model.kinematics import JOINT_NAMES

TORQUE = {'max_torque_step_nm': np.arange(7) + 10.0, 'p99_torque_step_nm': np.arange(7) + 1.0,
          'torque_hf_rms_nm': np.arange(7) + 0.25}


def test_the_comparison_shows_the_torque_in_the_errors_columns():
    controllers = ('rmrctc', 'ctc')
    table = {(scenario, 0.1, c): {'max_abs_error_deg': np.full(7, 0.01), **TORQUE}
             for scenario in ('sequential', 'simultaneous') for c in controllers}
    text = markdown(table, JOINT_NAMES, controllers)
    assert text.count('(torque command after the first 0.5 s') == 2
    assert text.count('| joint | rmrctc w_brk=0.1 | ctc w_brk=0.1 |') == 2
    assert text.count('| hip_flexion | 11 / 2 / 1.25 | 11 / 2 / 1.25 |') == 2
    assert 'rmrctc is at or under the paper on every joint (sequential).' in text


def _outcome(case, scale):
    torque = {key: values * scale for key, values in TORQUE.items()}
    return grid.Outcome(case, np.full(7, 0.1), np.full(7, 0.01), False, False, torque)


def test_the_grid_names_the_worst_torque_case():
    cases = grid.cases()[:2]
    text = grid.summary_markdown({'rmrctc': [_outcome(cases[0], 1.0), _outcome(cases[1], 2.0)]})
    worst = grid._case_text(cases[1])
    assert f'| after 0.5 s: worst largest torque step, N m | 32 (ankle_pronation; {worst}) |' \
        in text
    assert f'| after 0.5 s: worst p99 torque step, N m | 14 (ankle_pronation; {worst}) |' in text
    assert (f'| after 0.5 s: worst torque RMS above about 20 Hz, N m | 12.5 (ankle_pronation; '
            f'{worst}) |') in text


def test_the_monte_carlo_summary_has_the_torque_of_its_samples():
    def record(i, scale):
        figures = {'max_abs_error_deg': [0.01] * 7, 'bound_deg': [0.01] * 7}
        figures.update({key: (TORQUE[key] * scale).tolist() for key in TORQUE_KEYS})
        return {'sample': i, 'scenarios': {'sequential': figures}}
    records = {0: record(0, 1.0), 1: record(1, 3.0)}
    records[1]['scenarios']['sequential']['torque_hf_rms_nm'][0] = None  # too short a run
    text = monte_carlo.mc_summary(records, JOINT_NAMES)
    assert 'the torque command after the first 0.5 s per sample over 2 samples (N m)' in text
    assert '| hip_abduction | 20 | 30 | 2 | 3 | 0.25 | 0.25 |' in text
    assert '| hip_flexion | 22 | 33 | 4 | 6 | 2.5 | 3.75 |' in text

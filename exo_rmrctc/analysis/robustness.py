"""Section 6's robustness study: the plant's subject sweeps Table 6 (and a foot payload) while
the controller's model stays nominal; statistics per joint as Table 7, histograms as Fig. 20.

Table 7's statistics are read as: over every error sample (plant - reference, deg, every
time step) of every run in a sweep, the median, the standard deviation, and
|median| + 3 std ("Max Error (99.70 % coverage)").
"""
from dataclasses import dataclass
import multiprocessing
import sys
import time

import numpy as np

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import build_setup
from exo_rmrctc.core.simulator import simulate

__all__ = ['SWEEPS', 'PAPER_TABLE7_BOUND_DEG', 'run_study', 'Study', 'sweep_cases']

TABLE6_WEIGHTS_LB = (150.0, 160.0, 170.0, 180.0, 190.0, 200.0)
TABLE6_HEIGHTS_IN = (50.0, 55.0, 60.0, 65.0, 70.0, 75.0)
PAYLOADS_KG = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
NOMINAL_WEIGHT_LB, NOMINAL_HEIGHT_IN = 163.0, 67.0
SWEEPS = ('weight', 'height', 'payload')

# Table 7, mu + 3 sigma per joint (deg).
PAPER_TABLE7_BOUND_DEG = {'weight': (1.16, 4.54, 1.14, 4.58, 0.13, 0.97, 0.55),
                          'height': (0.113, 0.094, 0.070, 0.238, 0.073, 0.238, 0.0136)}


def sweep_cases():
    """(sweep, label, plant_simulator overrides) for every run of the study."""
    cases = []
    for w in TABLE6_WEIGHTS_LB:
        cases.append(('weight', f'{w:g} lb', {'plant_subject': 'weight_height',
                                              'plant_weight_lb': w,
                                              'plant_height_in': NOMINAL_HEIGHT_IN}))
    for h in TABLE6_HEIGHTS_IN:
        cases.append(('height', f'{h:g} in', {'plant_subject': 'weight_height',
                                              'plant_weight_lb': NOMINAL_WEIGHT_LB,
                                              'plant_height_in': h}))
    for p in PAYLOADS_KG:
        cases.append(('payload', f'{p:g} kg', {'plant_subject': 'model', 'payload_kg': p}))
    return cases


def _run_case(job):
    config_path, shared, controller, (sweep, label, plant) = job
    setup = build_setup(load_config(config_path, {'/**': shared, 'plant_simulator': plant}))
    result = simulate(setup, controller)
    err = np.degrees(result.error).astype(np.float32)
    return sweep, label, err, setup.plant_model.subject.label


@dataclass
class Study:
    """Errors (deg, float32, (n, 7)) per sweep and label, and the statistics derived."""

    errors: dict          # sweep -> {label: (n, 7)}
    joint_names: tuple
    scenario: str
    controller: str
    wall_s: float

    def stats(self, sweep):
        """(median (7,), std (7,), |median| + 3 std (7,)) over all samples of a sweep."""
        pooled = np.concatenate(list(self.errors[sweep].values()), axis=0).astype(float)
        med = np.median(pooled, axis=0)
        std = pooled.std(axis=0)
        return med, std, np.abs(med) + 3 * std

    def table_markdown(self):
        lines = [f'Scenario {self.scenario}, controller {self.controller}; statistics of every '
                 'error sample (plant - reference, deg) of every run in a sweep.', '',
                 '| joint | sweep | median | std | \\|median\\| + 3 std | paper (Table 7) |',
                 '|---|---|---|---|---|---|']
        for sweep in SWEEPS:
            med, std, bound = self.stats(sweep)
            paper = PAPER_TABLE7_BOUND_DEG.get(sweep)
            for j, name in enumerate(self.joint_names):
                ref = f'{paper[j]:g}' if paper else '-'
                lines.append(f'| {name} | {sweep} | {med[j]:.2e} | {std[j]:.2e} | '
                             f'{bound[j]:.2e} | {ref} |')
        return '\n'.join(lines) + '\n'

    def table_csv(self):
        rows = ['joint,sweep,median_deg,std_deg,bound_deg,paper_bound_deg']
        for sweep in SWEEPS:
            med, std, bound = self.stats(sweep)
            paper = PAPER_TABLE7_BOUND_DEG.get(sweep)
            for j, name in enumerate(self.joint_names):
                ref = f'{paper[j]:g}' if paper else ''
                rows.append(f'{name},{sweep},{med[j]:.6g},{std[j]:.6g},{bound[j]:.6g},{ref}')
        return '\n'.join(rows) + '\n'


def _progress(done, total, start, stream):
    width = 30
    filled = int(width * done / total)
    elapsed = time.perf_counter() - start
    stream.write(f'\r[{"#" * filled}{"." * (width - filled)}] {done}/{total} runs, '
                 f'{elapsed:5.1f} s')
    stream.flush()


def run_study(config_path=None, scenario='sequential', controller='rmrctc', processes=2,
              progress=True, cases=None):
    """Run every case of the study on `processes` worker processes; returns a Study."""
    from exo_rmrctc.core.kinematics import JOINT_NAMES
    shared = {'scenario': scenario}
    jobs = [(config_path, shared, controller, case) for case in (cases or sweep_cases())]
    errors = {sweep: {} for sweep in SWEEPS}
    start = time.perf_counter()
    stream = sys.stderr
    if progress:
        _progress(0, len(jobs), start, stream)
    ctx = multiprocessing.get_context('fork')
    with ctx.Pool(processes) as pool:
        for done, (sweep, label, err, _subject) in enumerate(
                pool.imap_unordered(_run_case, jobs), 1):
            errors[sweep][label] = err
            if progress:
                _progress(done, len(jobs), start, stream)
    if progress:
        stream.write('\n')
    return Study(errors, tuple(JOINT_NAMES), scenario, controller,
                 time.perf_counter() - start)

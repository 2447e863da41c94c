"""Section 6's robustness study (analysis/monte_carlo.py samples the same factors jointly).

The study varies one factor of the condition set at a time while the controller's model stays
nominal: the plant's weight and height over Table 6, a foot payload (weighed and entered into
the model, payload_case), the plant's friction and the command delay; statistics per joint as
Table 7, histograms as Fig. 20.

Table 7's statistics are read as: over every error sample (plant - reference, deg, every
time step) of every run in a sweep, the median, the standard deviation, and
|median| + 3 std ("Max Error (99.70 % coverage)").
"""
from dataclasses import dataclass
import multiprocessing
import signal
import sys
import time

import numpy as np

from exo_rmrctc.config import load_setup
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import simulate

__all__ = ['SWEEPS', 'SCENARIOS', 'PAPER_TABLE7_BOUND_DEG', 'run_study', 'Study',
           'sweep_cases', 'payload_case', 'merge', 'run_case', 'worker_pool', 'Progress']

TABLE6_WEIGHTS_LB = (150.0, 160.0, 170.0, 180.0, 190.0, 200.0)
TABLE6_HEIGHTS_IN = (50.0, 55.0, 60.0, 65.0, 70.0, 75.0)
PAYLOADS_KG = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
FRICTION_SCALES = (0.5, 0.75, 1.0, 1.25, 1.5)
DELAYS = (1, 2, 3, 4)
NOMINAL_WEIGHT_LB, NOMINAL_HEIGHT_IN = 163.0, 67.0
SWEEPS = ('weight', 'height', 'payload', 'friction', 'delay')
SCENARIOS = ('sequential', 'simultaneous')

# Table 7, mu + 3 sigma per joint (deg).
PAPER_TABLE7_BOUND_DEG = {'weight': (1.16, 4.54, 1.14, 4.58, 0.13, 0.97, 0.55),
                          'height': (0.113, 0.094, 0.070, 0.238, 0.073, 0.238, 0.0136)}

def _base_person(config):
    plant = config['plant_simulator']
    if plant['plant_subject'] == 'weight_height':
        return plant['plant_weight_lb'], plant['plant_height_in']
    return NOMINAL_WEIGHT_LB, NOMINAL_HEIGHT_IN


def sweep_cases(config=None):
    """(sweep, label, overrides) for every run of the study: each run changes one factor of
    the condition set `config` (a Config; None: the built-in defaults). Weight sweeps keep
    the plant's height, height sweeps its weight (the nominal subject's where the plant is
    not given by weight and height)."""
    config = load_config() if config is None else config
    weight0, height0 = _base_person(config)
    cases = []
    for w in TABLE6_WEIGHTS_LB:
        cases.append(('weight', f'{w:g} lb', {'plant_simulator': {
            'plant_subject': 'weight_height', 'plant_weight_lb': w,
            'plant_height_in': height0}}))
    for h in TABLE6_HEIGHTS_IN:
        cases.append(('height', f'{h:g} in', {'plant_simulator': {
            'plant_subject': 'weight_height', 'plant_weight_lb': weight0,
            'plant_height_in': h}}))
    for p in PAYLOADS_KG:
        cases.append(('payload', f'{p:g} kg', payload_case(p)))
    for s in FRICTION_SCALES:
        cases.append(('friction', f'x{s:g}', {'plant_simulator': {'friction_scale': s}}))
    for d in DELAYS:
        cases.append(('delay', f'{d} periods', {'plant_simulator': {'delay_periods': d},
                                                'simulator': {'delay_from': ''}}))
    return cases


def payload_case(payload_kg):
    """The overrides of a payload at the plant's foot, weighed and entered into the model
    (model_payload_kg), as what is strapped to the foot is on an exoskeleton: the studies
    vary the person, not what the controller is told (docs/results.md shows a payload the
    model does not know)."""
    return {'plant_simulator': {'payload_kg': payload_kg},
            '/**': {'model_payload_kg': payload_kg}}


def merge(*layers):
    out = {}
    for layer in layers:
        for section, values in (layer or {}).items():
            out.setdefault(section, {}).update(values)
    return out


def run_case(config_path, overrides, controller, duration=None):
    setup = load_setup(load_config(config_path, overrides))
    return setup, simulate(setup, controller, duration=duration)


def worker_pool(processes):
    """A fork Pool of `processes` workers whose SIGTERM and SIGINT act as by default.
    Pool.terminate (the end of a `with` block) stops its workers with SIGTERM; a worker that
    inherited a handler for it from whatever runs the study (a test runner, a node) outlived
    it, and the pool's exit then waited on that worker for ever (seen in the test suite: a
    worker waiting for a task that never came)."""
    return multiprocessing.get_context('fork').Pool(processes, initializer=_default_signals)


def _default_signals():
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run_case(job):
    config_path, overrides, scenario, controller, (sweep, label, case) = job
    setup, result = run_case(config_path, merge(overrides, {'/**': {'scenario': scenario}}, case),
                         controller)
    err = np.degrees(result.error).astype(np.float32)
    return scenario, sweep, label, err, setup.plant_model.subject.label


@dataclass
class Study:
    """Errors (deg, float32, (n, 7)) per scenario, sweep and label, and their statistics."""

    errors: dict          # scenario -> sweep -> {label: (n, 7)}
    joint_names: tuple
    controller: str
    wall_s: float
    conditions: str = ''
    label: str = ''       # what the tables call the controller (default: its name)

    @property
    def scenarios(self):
        return tuple(self.errors)

    def sweeps(self, scenario):
        return tuple(s for s in SWEEPS if self.errors[scenario].get(s))

    def stats(self, scenario, sweep):
        """(median (7,), std (7,), |median| + 3 std (7,)) over all samples of a sweep."""
        pooled = np.concatenate(list(self.errors[scenario][sweep].values()),
                                axis=0).astype(float)
        med = np.median(pooled, axis=0)
        std = pooled.std(axis=0)
        return med, std, np.abs(med) + 3 * std

    def table_markdown(self):
        lines = []
        for scenario in self.scenarios:
            sweeps = self.sweeps(scenario)
            header = ['joint']
            for sweep in sweeps:
                header.append(sweep)
                if sweep in PAPER_TABLE7_BOUND_DEG:
                    header.append(f'paper ({sweep})')
            who = self.label or self.controller
            lines += [f'**{scenario}**, {who}: |median| + 3 std of every error sample '
                      '(plant - reference, deg) of every run in a sweep',
                      '', '| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
            bounds = {s: self.stats(scenario, s)[2] for s in sweeps}
            for j, name in enumerate(self.joint_names):
                cells = [name]
                for sweep in sweeps:
                    v = bounds[sweep][j]
                    paper = PAPER_TABLE7_BOUND_DEG.get(sweep)
                    mark = ' (over)' if paper and v > paper[j] else ''
                    cells.append(f'{v:.3g}{mark}')
                    if paper:
                        cells.append(f'{paper[j]:g}')
                lines.append('| ' + ' | '.join(cells) + ' |')
            lines.append('')
        return '\n'.join(lines)

    def table_csv(self):
        rows = ['scenario,joint,sweep,median_deg,std_deg,bound_deg,paper_bound_deg']
        for scenario in self.scenarios:
            for sweep in self.sweeps(scenario):
                med, std, bound = self.stats(scenario, sweep)
                paper = PAPER_TABLE7_BOUND_DEG.get(sweep)
                for j, name in enumerate(self.joint_names):
                    ref = f'{paper[j]:g}' if paper else ''
                    rows.append(f'{scenario},{name},{sweep},{med[j]:.6g},{std[j]:.6g},'
                                f'{bound[j]:.6g},{ref}')
        return '\n'.join(rows) + '\n'


class Progress:
    """A one-line progress bar on stderr: done/total, elapsed, and the time left at the
    rate so far."""

    def __init__(self, total, unit, enabled=True, done=0, stream=None):
        self.total, self.unit, self.enabled = total, unit, enabled
        self.done, self.first = done, done
        self.start = time.perf_counter()
        self.stream = stream or sys.stderr
        self.show()

    def show(self):
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done / self.total) if self.total else width
        elapsed = time.perf_counter() - self.start
        rate = (self.done - self.first) / elapsed if elapsed > 0 else 0.0
        left = f', {(self.total - self.done) / rate:5.0f} s left' if rate > 0 else ''
        self.stream.write(f'\r[{"#" * filled}{"." * (width - filled)}] {self.done}/'
                          f'{self.total} {self.unit}, {elapsed:5.1f} s{left}')
        self.stream.flush()

    def step(self):
        self.done += 1
        self.show()

    def close(self):
        if self.enabled:
            self.stream.write('\n')


def run_study(config_path=None, overrides=None, scenarios=SCENARIOS, controller=None,
              processes=2, progress=True, cases=None, label=''):
    """Run every case of the study for each scenario on `processes` worker processes;
    returns a Study. overrides : {section: {name: value}} on top of config_path; controller :
    a name (None: the configuration's)."""
    from exo_rmrctc.core.model.kinematics import JOINT_NAMES
    base = load_config(config_path, overrides)
    controller = controller or base['/**']['controller']
    cases = sweep_cases(base) if cases is None else cases
    jobs = [(config_path, overrides, scenario, controller, case)
            for scenario in scenarios for case in cases]
    errors = {scenario: {sweep: {} for sweep in SWEEPS} for scenario in scenarios}
    start = time.perf_counter()
    bar = Progress(len(jobs), 'runs', progress)
    with worker_pool(processes) as pool:
        for scenario, sweep, case, err, _subject in pool.imap_unordered(_run_case, jobs):
            errors[scenario][sweep][case] = err
            bar.step()
    bar.close()
    return Study(errors, tuple(JOINT_NAMES), controller, time.perf_counter() - start,
                 conditions=base.source, label=label)

"""`exo-rmrctc results`: every figure docs/results.md quotes, computed afresh.

docs/results.md is prose around generated blocks, each between
``<!-- generated: NAME -->`` and ``<!-- end: NAME -->``. ``update`` rewrites every block from
this module's computations and ``stale`` lists the blocks whose text differs, so the figures in
the document are exactly what the code gives (test/analysis/test_results_doc.py).
"""
import multiprocessing
import re
import tempfile

import numpy as np
import yaml

from exo_rmrctc.analysis import robustness
from exo_rmrctc.analysis.metrics import PAPER_MAX_ERROR_DEG
from exo_rmrctc.config import load_setup
from exo_rmrctc.config import packaged
from exo_rmrctc.core.kinematics import JOINT_NAMES
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import simulate

__all__ = ['generate', 'update', 'stale', 'BLOCKS', 'MC_SAMPLES']

SCENARIOS = tuple(PAPER_MAX_ERROR_DEG)
OMEGAS = (0.1, 0.01)
START_S = 0.5          # the alternatives also report the max |error| after this start
MC_SAMPLES = 30      # enough to show the spread; `robustness --samples 1000` for more
V_100HZ = {'model_node': {'include_coriolis': True}}

# (label, controller, overrides on the realistic set); 'weighted' is config/weighted_pid.yaml
ABLATION = (
    ('RMRCTC', 'rmrctc', {}),
    ('without tau_f', 'rmrctc', {'joint_controller': {'friction_feedforward': False}}),
    ('with V (100 Hz)', 'rmrctc', V_100HZ),
    ('model at 1 kHz', 'rmrctc', {'/**': {'model_rate_ratio': 1}}),
    ('MRCTC', 'mrctc', {}),
)
ALTERNATIVES = (
    ('RMRCTC (Eq 54)', 'rmrctc', {}),
    ('V at 100 Hz', 'rmrctc', V_100HZ),
    ('inertia-weighted PID', 'rmrctc', 'weighted'),
    ('weighted PID + V at 100 Hz', 'rmrctc', ('weighted', V_100HZ)),
    ('observer 10 Hz', 'rmrctc', {'joint_controller': {'observer_hz': 10.0}}),
    ('observer 80 Hz', 'rmrctc', {'joint_controller': {'observer_hz': 80.0}}),
    ('CTC', 'ctc', {}),
)
# The observer's robustness: bandwidths (Hz; 0 = Eq 54 alone) x delays (periods) x Table 6's
# weight-height corners (lb, in) with and without a 5 kg payload, simultaneous scenario.
OBSERVER_HZ = (0.0, 10.0, 40.0, 80.0)
OBSERVER_DELAYS = (1, 2, 3)
OBSERVER_SUBJECTS = tuple((w, h, p) for w in (150.0, 200.0) for h in (50.0, 75.0)
                          for p in (0.0, 5.0))


def _overrides(spec):
    """A variant's overrides as a dict ('weighted': the weighted PID's file's section)."""
    parts = spec if isinstance(spec, tuple) else (spec,)
    out = {}
    for part in parts:
        if part == 'weighted':
            with open(packaged('weighted_pid.yaml')) as f:
                doc = yaml.safe_load(f)
            part = {s: dict(b['ros__parameters']) for s, b in doc.items()}
        for section, values in part.items():
            out.setdefault(section, {}).update(values)
    return out


def _max_errors(job):
    """(key, max |error| per joint over the run, and after START_S), deg."""
    key, path, overrides, controller, *hold = job
    result = simulate(load_setup(load_config(path, overrides)), controller,
                      hold_model=bool(hold and hold[0]))
    err = np.degrees(np.abs(result.error))
    return key, err.max(axis=0), err[result.t >= START_S].max(axis=0)


def _jobs(realistic):
    jobs = []
    for conditions, path in (('realistic', realistic), ('ideal', None)):
        for scenario in SCENARIOS:
            for omega in OMEGAS:
                for controller in ('rmrctc', 'mrctc', 'ctc'):
                    jobs.append((('compare', conditions, scenario, omega, controller), path,
                                 {'/**': {'scenario': scenario, 'friction_omega_brk': omega}},
                                 controller))
    for scenario in SCENARIOS:
        for hold in (False, True):
            jobs.append((('hold', scenario, hold), None, {'/**': {'scenario': scenario}},
                         'rmrctc', hold))
    for table, variants in (('ablation', ABLATION), ('alternatives', ALTERNATIVES)):
        for scenario in SCENARIOS:
            for label, controller, spec in variants:
                overrides = _overrides(spec)
                overrides.setdefault('/**', {})['scenario'] = scenario
                jobs.append(((table, scenario, label), realistic, overrides, controller))
    for hz in OBSERVER_HZ:
        for delay in OBSERVER_DELAYS:
            for w, h, p in OBSERVER_SUBJECTS:
                jobs.append((('observer', hz, delay, w, h, p), realistic, {
                    '/**': {'scenario': 'simultaneous'},
                    'joint_controller': {'observer_hz': hz},
                    'simulator': {'delay_periods': delay},
                    'plant_simulator': {'plant_subject': 'weight_height', 'plant_weight_lb': w,
                                        'plant_height_in': h, 'payload_kg': p}}, 'rmrctc'))
    return jobs


def _observer_table(runs):
    header = ['bandwidth'] + [f'delay {d}' for d in OBSERVER_DELAYS]
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for hz in OBSERVER_HZ:
        cells = [f'{hz:g} Hz' if hz else 'none (Eq 54)']
        for delay in OBSERVER_DELAYS:
            worst = {(w, h, p): runs['observer', hz, delay, w, h, p][0].max()
                     for w, h, p in OBSERVER_SUBJECTS}
            (w, h, p), value = max(worst.items(), key=lambda item: item[1])
            cells.append(f'{value:.3g} ({w:g} lb, {h:g} in, {p:g} kg)')
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _cell(value, paper):
    return f'{value:.3g}' + (' (over)' if value > paper else '')


def _variant_table(runs, table, variants, scenario, after=False):
    paper = PAPER_MAX_ERROR_DEG[scenario]
    labels = [v[0] for v in variants]
    header = ['joint', 'paper'] + labels
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for j, name in enumerate(JOINT_NAMES):
        cells = [name, f'{paper[j]:g}']
        for label in labels:
            whole, late = runs[table, scenario, label]
            cells.append(_cell((late if after else whole)[j], paper[j]))
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _compare_table(runs, conditions):
    from exo_rmrctc.analysis.paper_comparison import markdown
    table = {(sc, w, c): runs['compare', conditions, sc, w, c][0]
             for sc in SCENARIOS for w in OMEGAS for c in ('rmrctc', 'mrctc', 'ctc')}
    return markdown(table, JOINT_NAMES).strip()


def _hold_table(runs):
    short = ('hip_abd', 'hip_flex', 'hip_rot', 'knee_flex', 'knee_rot', 'ankle_dorsi',
             'ankle_pron')
    lines = ['| max \\|error\\| deg | ' + ' | '.join(short) + ' |', '|---|' + '---|' * 7]
    for scenario in SCENARIOS:
        for hold, what in ((False, 'model evaluated between ticks'), (True, 'model values held')):
            values = runs['hold', scenario, hold][0]
            lines.append(f'| {scenario}, {what} | ' + ' | '.join(f'{v:.2g}' for v in values)
                         + ' |')
    return '\n'.join(lines)


def _conditions_table(realistic):
    cfg = load_config(realistic)
    plant, sim = cfg['plant_simulator'], cfg['simulator']
    setup = load_setup(cfg)
    rows = [('controller model', setup.model.subject.label),
            ('plant', setup.plant_model.subject.label),
            ('friction (tau_f)', f'Table 5 rule, w_brk = {cfg["/**"]["friction_omega_brk"]:g} '
                                 'rad/s (the compare tables also run 0.01)'),
            ('plant friction', f'torques x{plant["friction_scale"]:g}, w_brk '
                               f'x{plant["omega_brk_scale"]:g}'),
            ('command delay', f'{sim["delay_periods"]} base period(s)'),
            ('encoder', f'{plant["encoder_bits"]} bits per revolution'),
            ('velocity', f'backward difference, first-order low-pass at '
                         f'{plant["velocity_filter_hz"]:g} Hz'),
            ('gains', 'config/realistic.yaml (designed over the range of motion)')]
    return '\n'.join(['| item | value |', '|---|---|'] + [f'| {a} | {b} |' for a, b in rows])


def generate(processes=2, progress=False):
    """{block name: markdown} of every block docs/results.md holds."""
    realistic = packaged('realistic.yaml')
    jobs = _jobs(realistic)
    runs = {}
    bar = robustness._Progress(len(jobs), 'runs', progress)
    with multiprocessing.get_context('fork').Pool(processes) as pool:
        for key, whole, late in pool.imap_unordered(_max_errors, jobs):
            runs[key] = (whole, late)
            bar.step()
    bar.close()
    blocks = {'conditions': _conditions_table(realistic),
              'compare-realistic': _compare_table(runs, 'realistic'),
              'compare-ideal': _compare_table(runs, 'ideal'), 'hold': _hold_table(runs),
              'observer-robustness': _observer_table(runs)}
    for table, variants in (('ablation', ABLATION), ('alternatives', ALTERNATIVES)):
        for scenario in SCENARIOS:
            blocks[f'{table}-{scenario}'] = _variant_table(runs, table, variants, scenario)
    for scenario in SCENARIOS:
        blocks[f'alternatives-{scenario}-after-start'] = _variant_table(
            runs, 'alternatives', ALTERNATIVES, scenario, after=True)
    weighted = _overrides('weighted')
    for name, overrides, label in (('table7', None, 'RMRCTC (Eq 54)'),
                                   ('table7-weighted', weighted, 'inertia-weighted PID')):
        study = robustness.run_study(realistic, overrides, processes=processes,
                                     progress=progress, label=label)
        blocks[name] = study.table_markdown().strip()
    with tempfile.TemporaryDirectory() as out:
        records = robustness.monte_carlo(f'{out}/mc.jsonl', MC_SAMPLES, realistic, weighted,
                                         processes=processes, progress=progress)
    blocks['monte-carlo-weighted'] = robustness.mc_summary(records, JOINT_NAMES).strip()
    return blocks


BLOCKS = ('conditions', 'compare-realistic', 'compare-ideal', 'hold', 'ablation-sequential',
          'ablation-simultaneous', 'alternatives-sequential', 'alternatives-simultaneous',
          'alternatives-sequential-after-start', 'alternatives-simultaneous-after-start',
          'observer-robustness', 'table7', 'table7-weighted', 'monte-carlo-weighted')
_BLOCK = re.compile(r'(<!-- generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(\n<!-- end: '
                    r'(?P=name) -->)', re.S)


def update(text, blocks):
    """The document with every generated block replaced; KeyError for a block not given."""
    return _BLOCK.sub(lambda m: m.group(1) + blocks[m.group('name')] + m.group(4), text)


def stale(text, blocks):
    """Names of the blocks whose text differs from `blocks`, and of the BLOCKS missing."""
    found = {m.group('name'): m.group('body') for m in _BLOCK.finditer(text)}
    return [name for name in BLOCKS if found.get(name) != blocks.get(name)]

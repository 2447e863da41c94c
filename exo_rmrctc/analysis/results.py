"""`exo-rmrctc results`: every figure docs/results.md quotes, computed afresh.

docs/results.md is prose around generated blocks, each between
``<!-- generated: NAME -->`` and ``<!-- end: NAME -->``. ``update`` rewrites every block from
this module's computations and ``stale`` lists the blocks whose text differs, so the figures in
the document are exactly what the code gives (test/analysis/test_results_doc.py).
"""
import re
import tempfile

import numpy as np

from exo_rmrctc.analysis import grid
from exo_rmrctc.analysis import monte_carlo
from exo_rmrctc.analysis import robustness
from exo_rmrctc.analysis.metrics import PAPER_MAX_ERROR_DEG
from exo_rmrctc.analysis.metrics import torque_quality
from exo_rmrctc.analysis.paper_comparison import COMPARED
from exo_rmrctc.config import load_setup
from exo_rmrctc.config import packaged
from exo_rmrctc.config import velocity_filter_text
from exo_rmrctc.core.control.laws import RECOMMENDED
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import simulate

__all__ = ['generate', 'update', 'stale', 'BLOCKS', 'MC_SAMPLES']

SCENARIOS = tuple(PAPER_MAX_ERROR_DEG)
OMEGAS = (0.1, 0.01)
START_S = 0.5          # the alternatives also report the max |error| after this start
MC_SAMPLES = 30      # enough to show the spread; `robustness --samples 1000` for more
V_100HZ = {'model_node': {'include_coriolis': True}}

# (label, controller, overrides on the realistic set)
ABLATION = (
    ('RMRCTC', 'rmrctc', {}),
    ('without tau_f', 'rmrctc', {'joint_controller': {'friction_feedforward': False}}),
    ('with V (100 Hz)', 'rmrctc', V_100HZ),
    ('model at 1 kHz', 'rmrctc', {'/**': {'model_rate_ratio': 1}}),
    ('MRCTC', 'mrctc', {}),
)
NO_LEARNING = {'joint_controller': {'friction_adaptation_s': 0.0}}
ALTERNATIVES = (
    ('RMRCTC (Eq 54)', 'rmrctc', {}),
    ('V at 100 Hz', 'rmrctc', V_100HZ),
    ('inertia-weighted PID', 'rmrctc-weighted', {}),
    ('weighted PID + V at 100 Hz', 'rmrctc-weighted', V_100HZ),
    ('weighted PD + observer', RECOMMENDED, NO_LEARNING),
    (f'{RECOMMENDED} (+ tau_f learnt)', RECOMMENDED, {}),
    ('CTC', 'ctc', {}),
)
# the controllers of the grid
GRID_CONTROLLERS = ('rmrctc', 'rmrctc-weighted', RECOMMENDED)
# A payload the model is not told of, on the realistic set's subject, simultaneous scenario.
UNKNOWN_PAYLOADS_KG = (1.0, 2.5, 5.0)


def _max_errors(job):
    """(key, max |error| per joint over the run, and after START_S (deg), the torque
    command's torque_quality (N m)); a grid case's Outcome, None, None."""
    key, path, overrides, controller, *hold = job
    if key[0] == 'grid':
        return key, grid.run_case((path, controller, key[2])), None, None
    result = simulate(load_setup(load_config(path, overrides)), controller,
                      hold_model=bool(hold and hold[0]))
    err = np.degrees(np.abs(result.error))
    return key, err.max(axis=0), err[result.t >= START_S].max(axis=0), torque_quality(result)


def _jobs(realistic):
    jobs = []
    for conditions, path in (('realistic', realistic), ('ideal', None)):
        for scenario in SCENARIOS:
            for omega in OMEGAS:
                for controller in COMPARED:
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
                overrides = {section: dict(values) for section, values in spec.items()}
                overrides.setdefault('/**', {})['scenario'] = scenario
                jobs.append(((table, scenario, label), realistic, overrides, controller))
    for controller in GRID_CONTROLLERS:
        for case in grid.cases():
            jobs.append((('grid', controller, case), realistic, None, controller))
    for controller in ('rmrctc', RECOMMENDED):
        for payload in UNKNOWN_PAYLOADS_KG:
            jobs.append((('unknown', controller, payload), realistic, {
                '/**': {'scenario': 'simultaneous', 'model_payload_kg': 0.0},
                'plant_simulator': {'payload_kg': payload}}, controller))
    return jobs


def _unknown_table(runs):
    header = ['payload not told to the model'] + [
        f'{c}: {what}' for c in ('rmrctc', RECOMMENDED) for what in ('whole run', 'after 0.5 s')]
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for payload in UNKNOWN_PAYLOADS_KG:
        cells = [f'{payload:g} kg']
        for controller in ('rmrctc', RECOMMENDED):
            whole, late, _torque = runs['unknown', controller, payload]
            for values in (whole, late):
                j = int(np.argmax(values))
                cells.append(f'{values[j]:.3g} ({JOINT_NAMES[j]})')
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
            whole, late, _torque = runs[table, scenario, label]
            cells.append(_cell((late if after else whole)[j], paper[j]))
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _compare_table(runs, conditions):
    from exo_rmrctc.analysis.paper_comparison import markdown
    table = {}
    for key in ((sc, w, c) for sc in SCENARIOS for w in OMEGAS for c in COMPARED):
        whole, _late, torque = runs[('compare', conditions) + key]
        table[key] = {'max_abs_error_deg': whole, **torque}
    return markdown(table, JOINT_NAMES, COMPARED).strip()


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
    plant = cfg['plant_simulator']
    setup = load_setup(cfg)
    rows = [('controller', f'{cfg["/**"]["controller"]} (any other by name)'),
            ('controller model', setup.model.subject.label),
            ('plant', setup.plant_model.subject.label),
            ('friction (tau_f)', f'Table 5 rule, w_brk = {cfg["/**"]["friction_omega_brk"]:g} '
                                 'rad/s (the compare tables also run 0.01)'),
            ('plant friction', f'torques x{plant["friction_scale"]:g}, w_brk '
                               f'x{plant["omega_brk_scale"]:g}'),
            ('command delay', f'{plant["delay_periods"]} base period(s)'),
            ('encoder', f'{plant["encoder_bits"]} bits per revolution'),
            ('velocity', f'backward difference, first-order low-pass at '
                         f'{velocity_filter_text(cfg["/**"]["velocity_filter_hz"])}'),
            ('gains', 'config/realistic.yaml (designed over the range of motion)')]
    return '\n'.join(['| item | value |', '|---|---|'] + [f'| {a} | {b} |' for a, b in rows])


def generate(processes=2, progress=False):
    """{block name: markdown} of every block docs/results.md holds."""
    realistic = packaged('realistic.yaml')
    jobs = _jobs(realistic)
    runs, outcomes = {}, {c: [] for c in GRID_CONTROLLERS}
    bar = robustness.Progress(len(jobs), 'runs', progress)
    with robustness.worker_pool(processes) as pool:
        for key, whole, late, torque in pool.imap_unordered(_max_errors, jobs):
            if key[0] == 'grid':
                outcomes[key[1]].append(whole)
            else:
                runs[key] = (whole, late, torque)
            bar.step()
    bar.close()
    for controller in outcomes:
        outcomes[controller].sort(key=lambda o: grid.cases().index(o.case))
    blocks = {'conditions': _conditions_table(realistic),
              'compare-realistic': _compare_table(runs, 'realistic'),
              'compare-ideal': _compare_table(runs, 'ideal'), 'hold': _hold_table(runs),
              'grid': grid.summary_markdown(outcomes), 'unknown-payload': _unknown_table(runs)}
    for table, variants in (('ablation', ABLATION), ('alternatives', ALTERNATIVES)):
        for scenario in SCENARIOS:
            blocks[f'{table}-{scenario}'] = _variant_table(runs, table, variants, scenario)
    for scenario in SCENARIOS:
        blocks[f'alternatives-{scenario}-after-start'] = _variant_table(
            runs, 'alternatives', ALTERNATIVES, scenario, after=True)
    for name, controller in (('table7', 'rmrctc'), ('table7-observer', RECOMMENDED)):
        study = robustness.run_study(realistic, None, controller=controller,
                                     processes=processes, progress=progress)
        blocks[name] = study.table_markdown().strip()
    with tempfile.TemporaryDirectory() as out:
        records = monte_carlo.monte_carlo(f'{out}/mc.jsonl', MC_SAMPLES, realistic, None,
                                         controller=RECOMMENDED, processes=processes,
                                         progress=progress)
    blocks['monte-carlo-observer'] = monte_carlo.mc_summary(records, JOINT_NAMES).strip()
    return blocks


BLOCKS = ('conditions', 'compare-realistic', 'compare-ideal', 'hold', 'ablation-sequential',
          'ablation-simultaneous', 'alternatives-sequential', 'alternatives-simultaneous',
          'alternatives-sequential-after-start', 'alternatives-simultaneous-after-start',
          'grid', 'unknown-payload', 'table7', 'table7-observer', 'monte-carlo-observer')
_BLOCK = re.compile(r'(<!-- generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(\n<!-- end: '
                    r'(?P=name) -->)', re.S)


def update(text, blocks):
    """The document with every generated block replaced; KeyError for a block not given."""
    return _BLOCK.sub(lambda m: m.group(1) + blocks[m.group('name')] + m.group(4), text)


def stale(text, blocks):
    """Names of the blocks whose text differs from `blocks`, and of the BLOCKS missing."""
    found = {m.group('name'): m.group('body') for m in _BLOCK.finditer(text)}
    return [name for name in BLOCKS if found.get(name) != blocks.get(name)]

"""A Monte Carlo over the factors of Section 6's study (analysis/robustness.py), sampled
jointly: subjects, payloads, friction and delays. Each sample's record holds every scenario's
max |error| and Table 7 bound per joint, and the torque command's steps and RMS above about
20 Hz after the start transient (analysis.metrics.torque_quality); it is written as it goes to
a JSON-lines file and resumed from it, on local processes or a dask.distributed cluster.
"""
import json
import pathlib

import numpy as np

from exo_rmrctc.analysis.metrics import TORQUE_AFTER_S
from exo_rmrctc.analysis.metrics import TORQUE_KEYS
from exo_rmrctc.analysis.metrics import torque_quality
from exo_rmrctc.analysis.robustness import merge
from exo_rmrctc.analysis.robustness import PAPER_TABLE7_BOUND_DEG
from exo_rmrctc.analysis.robustness import payload_case
from exo_rmrctc.analysis.robustness import Progress
from exo_rmrctc.analysis.robustness import run_case
from exo_rmrctc.analysis.robustness import SCENARIOS
from exo_rmrctc.analysis.robustness import worker_pool
from exo_rmrctc.core.params import load_config

__all__ = ['monte_carlo', 'mc_sample', 'mc_summary', 'mc_parameters', 'MC_RANGES']

# The Monte Carlo's joint distribution: independent uniforms over Table 6, the payload range,
# friction +-50 % (torques and breakaway velocity each), and 1..3 periods of delay.
MC_RANGES = {'plant_weight_lb': (150.0, 200.0), 'plant_height_in': (50.0, 75.0),
             'payload_kg': (0.0, 5.0), 'friction_scale': (0.5, 1.5),
             'omega_brk_scale': (0.5, 1.5), 'delay_periods': (1, 3)}


def mc_parameters(seed, index):
    """The factors of Monte Carlo sample `index` (its own random stream, so any sample can
    be recomputed alone, in any order, on any worker)."""
    rng = np.random.default_rng([int(seed), int(index)])
    out = {}
    for name, (lo, hi) in MC_RANGES.items():
        out[name] = int(rng.integers(lo, hi + 1)) if name == 'delay_periods' else \
            round(float(rng.uniform(lo, hi)), 6)
    return out


def mc_sample(job):
    """One Monte Carlo sample on every scenario: a JSON-ready record (a torque figure a run
    too short for it has is None)."""
    config_path, overrides, scenarios, controller, seed, index, duration = job
    factors = mc_parameters(seed, index)
    case = merge(payload_case(factors['payload_kg']), {
        'plant_simulator': {'plant_subject': 'weight_height',
                            'plant_weight_lb': factors['plant_weight_lb'],
                            'plant_height_in': factors['plant_height_in'],
                            'friction_scale': factors['friction_scale'],
                            'omega_brk_scale': factors['omega_brk_scale'],
                            'delay_periods': factors['delay_periods']},
        'simulator': {'delay_from': ''}})
    record = {'sample': int(index), 'factors': factors, 'scenarios': {}}
    for scenario in scenarios:
        _setup, result = run_case(config_path, merge(overrides, {'/**': {'scenario': scenario}},
                                                  case), controller, duration)
        err = np.degrees(result.error)
        med = np.median(err, axis=0)
        record['scenarios'][scenario] = {
            'max_abs_error_deg': np.abs(err).max(axis=0).round(6).tolist(),
            'bound_deg': (np.abs(med) + 3 * err.std(axis=0)).round(6).tolist()}
        for key, values in torque_quality(result).items():
            record['scenarios'][scenario][key] = [round(float(v), 6) if np.isfinite(v) else
                                                  None for v in values]
    return record


def _read_results(path, header):
    """The records already in a results file written for the same header; a torn last line
    (an interrupted run) is dropped and rewritten."""
    records = {}
    if not path.exists():
        return records
    lines = path.read_text().splitlines()
    if lines:
        first = json.loads(lines[0])
        if first.get('header') != header:
            raise ValueError(f'{path} must hold no samples or those of this Monte Carlo (it '
                             "holds another Monte Carlo's, of another seed, conditions, "
                             'controller or figures: give another --out or delete it)')
    good = lines[:1]
    for line in lines[1:]:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            break
        records[record['sample']] = record
        good.append(line)
    path.write_text(''.join(g + '\n' for g in good))
    return records


def monte_carlo(out_path, samples, config_path=None, overrides=None, scenarios=SCENARIOS,
                controller=None, processes=2, scheduler=None, seed=0, progress=True,
                duration=None):
    """Run Monte Carlo samples 0..samples-1, appending each record to out_path (JSON lines,
    a header first) as it completes. Samples already in the file are kept, so a run that
    was interrupted resumes where it stopped. Local worker processes by default; with
    `scheduler` (a dask.distributed scheduler address, or a Client), on that cluster.
    Returns the records of every sample, by index."""
    path = pathlib.Path(out_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    controller = controller or load_config(config_path, overrides)['/**']['controller']
    header = {'samples_of': 'exo_rmrctc monte carlo', 'seed': int(seed),
              'controller': controller, 'scenarios': list(scenarios),
              'conditions': load_config(config_path, overrides).to_yaml(),
              'duration_s': duration, 'ranges': {k: list(v) for k, v in MC_RANGES.items()},
              'figures': ['max_abs_error_deg', 'bound_deg', *TORQUE_KEYS],
              'torque_after_s': TORQUE_AFTER_S}
    records = _read_results(path, header)
    if not path.exists() or path.stat().st_size == 0:
        path.write_text(json.dumps({'header': header}) + '\n')
    todo = [i for i in range(samples) if i not in records]
    jobs = [(config_path, overrides, tuple(scenarios), controller, seed, i, duration)
            for i in todo]
    bar = Progress(samples, 'samples', progress, done=samples - len(todo))
    with open(path, 'a') as f:
        for record in _map(jobs, processes, scheduler):
            f.write(json.dumps(record) + '\n')
            f.flush()
            records[record['sample']] = record
            bar.step()
    bar.close()
    return {i: records[i] for i in range(samples)}


def _map(jobs, processes, scheduler):
    """mc_sample over jobs, yielding records as they complete."""
    if not jobs:
        return
    if scheduler is None:
        with worker_pool(processes) as pool:
            yield from pool.imap_unordered(mc_sample, jobs)
        return
    from distributed import as_completed
    from distributed import Client
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = client.map(mc_sample, jobs, pure=False)
        for future in as_completed(futures):
            yield future.result()
    finally:
        if client is not scheduler:
            client.close()


def mc_summary(records, joint_names):
    """Markdown: per scenario and joint, the median, 99th percentile and largest of the
    samples' max |error| with the share of samples at or under the paper's Section 5, and the
    largest of the samples' |median| + 3 std against Table 7's bounds (weight, height); then
    the median and largest of the samples' torque figures (N m, torque_quality)."""
    from exo_rmrctc.analysis.metrics import PAPER_MAX_ERROR_DEG
    records = list(records.values()) if isinstance(records, dict) else list(records)
    lines = []
    for scenario in records[0]['scenarios']:
        maxes = np.array([r['scenarios'][scenario]['max_abs_error_deg'] for r in records])
        bounds = np.array([r['scenarios'][scenario]['bound_deg'] for r in records])
        paper = np.array(PAPER_MAX_ERROR_DEG[scenario])
        lines += [f'**{scenario}**: max |error| and |median| + 3 std per sample over '
                  f'{len(records)} samples (deg)', '',
                  '| joint | max: median | max: p99 | max: largest | paper (Section 5) | '
                  'samples at or under the paper | mu + 3 sigma: largest | Table 7 (weight, '
                  'height) |', '|---|---|---|---|---|---|---|---|']
        for j, name in enumerate(joint_names):
            col = maxes[:, j]
            table7 = ', '.join(f'{PAPER_TABLE7_BOUND_DEG[s][j]:g}' for s in ('weight',
                                                                           'height'))
            lines.append(f'| {name} | {np.median(col):.3g} | {np.percentile(col, 99):.3g} | '
                         f'{col.max():.3g} | {paper[j]:g} | '
                         f'{100 * np.mean(col <= paper[j]):.1f} % | {bounds[:, j].max():.3g} | '
                         f'{table7} |')
        lines += ['', f'**{scenario}**: the torque command after the first {TORQUE_AFTER_S:g} '
                  f's per sample over {len(records)} samples (N m)', '',
                  '| joint | largest step: median | largest step: largest | p99 step: median | '
                  'p99 step: largest | RMS above about 20 Hz: median | RMS above about 20 Hz: '
                  'largest |', '|---|---|---|---|---|---|---|']
        torque = {key: _figure(records, scenario, key) for key in TORQUE_KEYS}
        for j, name in enumerate(joint_names):
            cells = [name]
            for key in TORQUE_KEYS:
                col = torque[key][:, j][np.isfinite(torque[key][:, j])]
                cells += [f'{np.median(col):.3g}', f'{col.max():.3g}'] if col.size else \
                    ['none', 'none']
            lines.append('| ' + ' | '.join(cells) + ' |')
        lines.append('')
    return '\n'.join(lines)


def _figure(records, scenario, key):
    """(samples, joints) of a record figure, NaN where a sample has none."""
    return np.array([[np.nan if v is None else v for v in r['scenarios'][scenario][key]]
                     for r in records], dtype=float)

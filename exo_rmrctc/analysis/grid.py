"""The realistic grid: each controller on other people, payloads, delays and friction than the
realistic set's, both scenarios, with the targets a controller for a plant that is not its
model must meet (docs/results.md):

* no divergence and no end-stop contact anywhere;
* after the first START_S, at or under the paper's Section 5 on every joint in every case;
* over the whole run, start included, at most WHOLE_RUN_DEG anywhere;

and beside them, with no target yet, the worst case of the torque command's steps and RMS
above about 20 Hz (analysis.metrics.torque_quality).

The plant is the realistic set's default subject and Table 6's four corners, each with a
payload at the foot (weighed and entered into the model, robustness.payload_case), a command
delay and a friction scale; the controller's model stays the realistic set's.
"""
from dataclasses import dataclass
import itertools

import numpy as np

from exo_rmrctc.analysis.metrics import PAPER_MAX_ERROR_DEG
from exo_rmrctc.analysis.metrics import TORQUE_AFTER_S
from exo_rmrctc.analysis.metrics import torque_quality
from exo_rmrctc.analysis.robustness import payload_case
from exo_rmrctc.config import load_setup
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.kinematics import STOP_MARGIN_DEG
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import simulate

__all__ = ['SUBJECTS', 'PAYLOADS_KG', 'DELAYS', 'FRICTION_SCALES', 'START_S', 'WHOLE_RUN_DEG',
           'cases', 'run_case', 'Outcome', 'summary_markdown']

SUBJECTS = ((180.0, 70.0), (150.0, 50.0), (150.0, 75.0), (200.0, 50.0), (200.0, 75.0))
PAYLOADS_KG = (0.0, 2.5, 5.0)
DELAYS = (1, 2, 3)
FRICTION_SCALES = (0.5, 1.5)
START_S = 0.5
WHOLE_RUN_DEG = 1.0


def cases():
    """(scenario, weight lb, height in, payload kg, delay periods, friction scale) of every
    run, in a fixed order."""
    return list(itertools.product(PAPER_MAX_ERROR_DEG, SUBJECTS, PAYLOADS_KG, DELAYS,
                                  FRICTION_SCALES))


def overrides(case, controller):
    """The parameter overrides of one case on top of the realistic set."""
    scenario, (weight, height), payload, delay, friction = case
    out = payload_case(payload)
    out['/**'].update(scenario=scenario, controller=controller)
    out['plant_simulator'].update(plant_subject='weight_height', plant_weight_lb=weight,
                                  plant_height_in=height, delay_periods=delay,
                                  friction_scale=friction)
    return out


@dataclass
class Outcome:
    """One case's result: max |error| per joint (deg) over the whole run and after START_S,
    whether the leg diverged (a non-finite state or beyond the end stops' range), whether
    it touched an end stop, and the torque command's torque_quality ({key: (7,)}, N m)."""

    case: tuple
    whole: np.ndarray
    after: np.ndarray
    diverged: bool
    contact: bool
    torque: dict


def run_case(job):
    """Outcome of (config_path, controller, case): picklable for a process pool."""
    path, controller, case = job
    result = simulate(load_setup(load_config(path, overrides(case, controller))))
    err = np.degrees(np.abs(result.error))
    finite = bool(np.all(np.isfinite(result.q)))
    lower, upper = position_limits()
    stop = np.radians(STOP_MARGIN_DEG)
    contact = bool(np.any(result.q <= lower - stop) | np.any(result.q >= upper + stop))
    if not finite:
        err = np.full_like(err, np.inf)
    return Outcome(case, err.max(axis=0), err[result.t >= START_S].max(axis=0), not finite,
                   contact, torque_quality(result))


def _case_text(case):
    scenario, (weight, height), payload, delay, friction = case
    return (f'{scenario}, {weight:g} lb {height:g} in, {payload:g} kg, delay {delay}, '
            f'friction x{friction:g}')


# (row label, Outcome.torque key) of the torque rows of the summary
_TORQUE_ROWS = ((f'after {TORQUE_AFTER_S:g} s: worst largest torque step, N m',
                'max_torque_step_nm'),
               (f'after {TORQUE_AFTER_S:g} s: worst p99 torque step, N m', 'p99_torque_step_nm'),
               (f'after {TORQUE_AFTER_S:g} s: worst torque RMS above about 20 Hz, N m',
                'torque_hf_rms_nm'))


def _worst_torque(runs, key):
    """'value (joint; case)' of the largest finite torque figure `key` over runs."""
    found = [(o.torque[key][j], j, o) for o in runs
             for j in np.flatnonzero(np.isfinite(o.torque[key]))]
    if not found:
        return 'none'
    v, j, o = max(found, key=lambda item: item[0])
    return f'{v:.3g} ({JOINT_NAMES[j]}; {_case_text(o.case)})'


def summary_markdown(outcomes):
    """{controller: [Outcome]} as the table of the grid's targets, each cell the worst case,
    then the worst case of each torque figure."""
    header = ['target'] + list(outcomes)
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    whole = 'whole run: worst max \\|error\\|, deg'       # (a bare | would end the cell)
    rows = {'diverged or end-stop contact': [], f'after {START_S:g} s: worst max / paper': [],
            f'after {START_S:g} s: cases over the paper': [], whole: []}
    for runs in outcomes.values():
        n = len(runs)
        bad = sum(o.diverged or o.contact for o in runs)
        rows['diverged or end-stop contact'].append(f'{bad} of {n}')
        ratio = [(o.after / np.array(PAPER_MAX_ERROR_DEG[o.case[0]]), o) for o in runs]
        r, o = max(ratio, key=lambda item: item[0].max())
        j = int(np.argmax(r))
        rows[f'after {START_S:g} s: worst max / paper'].append(
            f'{r[j]:.3g}{" (over)" if r[j] > 1.0 else ""} ({JOINT_NAMES[j]}; '
            f'{_case_text(o.case)})')
        over = sum(bool(np.any(v > 1.0)) for v, _o in ratio)
        rows[f'after {START_S:g} s: cases over the paper'].append(f'{over} of {n}')
        o = max(runs, key=lambda o: o.whole.max())
        j = int(np.argmax(o.whole))
        rows[whole].append(
            f'{o.whole[j]:.3g}{" (over)" if o.whole[j] > WHOLE_RUN_DEG else ""} '
            f'({JOINT_NAMES[j]}; {_case_text(o.case)})')
        for label, key in _TORQUE_ROWS:
            rows.setdefault(label, []).append(_worst_torque(runs, key))
    for label, cells in rows.items():
        lines.append('| ' + ' | '.join([label] + cells) + ' |')
    return '\n'.join(lines)

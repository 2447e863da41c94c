"""Section 5 side by side: our max |error| per joint next to the paper's, for the paper's
RMRCTC, MRCTC, CTC and the controller for a plant that is not the model on the same plant and
conditions (a configuration: the realistic set, or the ideal one), both scenarios, both
breakaway velocities of the controller's friction model (the plant's follow through
omega_brk_scale), and beside the errors the torque command's steps and RMS above about 20 Hz
after the start transient (analysis.metrics.torque_quality), which the errors hide.
`exo-rmrctc compare` prints it; docs/results.md quotes it."""
import numpy as np

from exo_rmrctc.analysis.metrics import PAPER_MAX_ERROR_DEG
from exo_rmrctc.analysis.metrics import TORQUE_AFTER_S
from exo_rmrctc.analysis.metrics import TORQUE_KEYS
from exo_rmrctc.analysis.metrics import torque_quality
from exo_rmrctc.config import load_setup
from exo_rmrctc.core.control.laws import PAPER
from exo_rmrctc.core.control.laws import RECOMMENDED
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import simulate

__all__ = ['comparison', 'figures', 'markdown', 'COMPARED']

COMPARED = (PAPER, 'mrctc', 'ctc', RECOMMENDED)


def comparison(config_path=None, overrides=None, omegas=(0.1, 0.01), controllers=COMPARED):
    """{(scenario, omega_brk, controller): figures(result) of its run}."""
    table = {}
    for scenario in PAPER_MAX_ERROR_DEG:
        for omega in omegas:
            layer = {section: dict(values) for section, values in (overrides or {}).items()}
            layer.setdefault('/**', {}).update(scenario=scenario, friction_omega_brk=omega)
            setup = load_setup(load_config(config_path, layer))
            for controller in controllers:
                result = simulate(setup, controller)
                table[scenario, omega, controller] = figures(result)
    return table


def figures(result):
    """What the comparison shows of a run: {'max_abs_error_deg': max |error| per joint (7,),
    deg} and torque_quality's figures ((7,), N m)."""
    return {'max_abs_error_deg': np.degrees(np.abs(result.error).max(0)),
            **torque_quality(result)}


def markdown(table, joint_names, controllers=COMPARED):
    """The comparison as markdown; '(over)' marks the paper's RMRCTC and the recommended
    controller where they are over the paper, with a verdict line for each; then, in the
    same columns, each run's torque command: largest step / p99 step / RMS above about
    20 Hz."""
    judged = [c for c in (PAPER, RECOMMENDED) if c in controllers]
    lines = []
    for scenario, paper in PAPER_MAX_ERROR_DEG.items():
        omegas = sorted({k[1] for k in table if k[0] == scenario}, reverse=True)
        header = ['joint', 'paper RMRCTC'] + [f'{c} w_brk={w:g}' for w in omegas
                                              for c in controllers]
        lines += [f'**{scenario}** (max |error|, deg)', '', '| ' + ' | '.join(header) + ' |',
                  '|' + '---|' * len(header)]
        for j, name in enumerate(joint_names):
            cells = [name, f'{paper[j]:g}']
            for w in omegas:
                for c in controllers:
                    v = table[scenario, w, c]['max_abs_error_deg'][j]
                    mark = ' (over)' if c in judged and v > paper[j] else ''
                    cells.append(f'{v:.4f}{mark}')
            lines.append('| ' + ' | '.join(cells) + ' |')
        lines.append('')
        for c in judged:
            under = all(np.all(table[scenario, w, c]['max_abs_error_deg'] <= np.array(paper))
                        for w in omegas)
            verdict = 'at or under' if under else 'NOT under'
            lines.append(f'{c} is {verdict} the paper on every joint ({scenario}).')
        lines += ['', f'**{scenario}** (torque command after the first {TORQUE_AFTER_S:g} s, '
                  'N m: largest step / p99 step per period / RMS above about 20 Hz)', '',
                  '| ' + ' | '.join(['joint'] + header[2:]) + ' |',
                  '|' + '---|' * (len(header) - 1)]
        for j, name in enumerate(joint_names):
            cells = [name] + [' / '.join(f'{table[scenario, w, c][key][j]:.3g}'
                                         for key in TORQUE_KEYS)
                              for w in omegas for c in controllers]
            lines.append('| ' + ' | '.join(cells) + ' |')
        lines.append('')
    return '\n'.join(lines)

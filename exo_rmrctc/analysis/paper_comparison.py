"""Section 5 side by side: our max |error| per joint next to the paper's, for RMRCTC, MRCTC
and CTC on the same plant and conditions (a configuration: the realistic set, or the ideal
one), both scenarios, both breakaway velocities of the controller's friction model (the
plant's follow through omega_brk_scale). `exo-rmrctc compare` prints it; docs/results.md
quotes it."""
import numpy as np

from exo_rmrctc.analysis.metrics import PAPER_MAX_ERROR_DEG
from exo_rmrctc.config import load_setup
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import CONTROLLERS
from exo_rmrctc.core.simulator import simulate

__all__ = ['comparison', 'markdown']


def comparison(config_path=None, overrides=None, omegas=(0.1, 0.01)):
    """{(scenario, omega_brk, controller): max |error| per joint (7,) deg}."""
    table = {}
    for scenario in PAPER_MAX_ERROR_DEG:
        for omega in omegas:
            layer = {section: dict(values) for section, values in (overrides or {}).items()}
            layer.setdefault('/**', {}).update(scenario=scenario, friction_omega_brk=omega)
            setup = load_setup(load_config(config_path, layer))
            for controller in CONTROLLERS:
                result = simulate(setup, controller)
                table[scenario, omega, controller] = np.degrees(np.abs(result.error).max(0))
    return table


def markdown(table, joint_names):
    lines = []
    for scenario, paper in PAPER_MAX_ERROR_DEG.items():
        omegas = sorted({k[1] for k in table if k[0] == scenario}, reverse=True)
        header = ['joint', 'paper RMRCTC'] + [f'{c.upper()} w_brk={w:g}' for w in omegas
                                              for c in CONTROLLERS]
        lines += [f'**{scenario}** (max |error|, deg)', '', '| ' + ' | '.join(header) + ' |',
                  '|' + '---|' * len(header)]
        for j, name in enumerate(joint_names):
            cells = [name, f'{paper[j]:g}']
            for w in omegas:
                for c in CONTROLLERS:
                    v = table[scenario, w, c][j]
                    mark = '' if c != 'rmrctc' or v <= paper[j] else ' (over)'
                    cells.append(f'{v:.4f}{mark}')
            lines.append('| ' + ' | '.join(cells) + ' |')
        rm = [table[scenario, w, 'rmrctc'] <= np.array(paper) for w in omegas]
        verdict = 'at or under' if all(np.all(r) for r in rm) else 'NOT under'
        lines += ['', f'RMRCTC is {verdict} the paper on every joint ({scenario}).', '']
    return '\n'.join(lines)

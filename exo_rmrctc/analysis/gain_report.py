"""`exo-rmrctc gains`: discrete closed-loop poles and margins of a configuration's loops.

The joint law's loop is the one its class provides (core/control/law.JointLaw.sampled_loop,
core/tuning/sampled.py); the reference model's loop 1 is added for every law that runs one.
"""
import numpy as np

from exo_rmrctc.config import load_setup
from exo_rmrctc.config import velocity_filter_text
from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.discrete import estimate_gains
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.run_setup import model_subject
from exo_rmrctc.core.trajectory import scenario
from exo_rmrctc.core.tuning import design as gain_design
from exo_rmrctc.core.tuning import stability
from exo_rmrctc.core.tuning.sampled import pole_text

__all__ = ['report', 'designed', 'pole_lines', 'sampled_loop', 'workspace']


def _law(config):
    return by_name(config['/**']['controller'])


def sampled_loop(config):
    """The configuration's joint law's loop (core/tuning/sampled.py)."""
    return _law(config).sampled_loop(config['joint_controller'])


def workspace(setup, loop):
    """The loop's workspace for the model's person, without the payload it was told of, over
    the configured trajectory and both protocol scenarios."""
    trajectories = [setup.trajectory, scenario('sequential'), scenario('simultaneous')]
    return loop.workspace(model_subject(setup.config['/**']), trajectories)


def velocity_alpha(config):
    """The velocity filter gains per joint of the configuration's encoder (None: exact
    velocity)."""
    p = config['/**']
    return estimate_gains(p['velocity_filter_hz'], p['base_period_s'])


def config_delay(config, loop):
    """The worst command delay (base periods) a configuration's loops must tolerate: its
    plant's delay_periods, or the largest delay its delay_from bag measured, and at least
    the delay the loop is designed for."""
    return max(load_setup(config).command_delay().max_delay, loop.least_delay)


def _runs_model(config):
    return _law(config).model != 'pass'


def pole_lines(config):
    """Every joint's discrete closed-loop poles, per loop and case (largest |z| first)."""
    setup = load_setup(config)
    loop = sampled_loop(config)
    lines = ['', 'closed-loop poles z (loop 2 at J_min / J_max, delay 0; loop 1)']
    lines += loop.pole_lines(workspace(setup, loop), setup.rates.base_period,
                             velocity_alpha(config))
    if _runs_model(config):
        mn = config['model_node']
        lines += [f'{name:19s} loop 1      : ' + pole_text(stability.model_closed_loop(
            mn['kp'][j], mn['kv'][j], setup.rates.model_period))
            for j, name in enumerate(JOINT_NAMES)]
    return lines


def report(config, delay=None):
    """(lines of text, all_stable) for the configuration's loops, the base-rate loops
    checked for command delays of 0..delay periods (None: the configuration's delay) with
    the configuration's velocity estimate; every unstable range-of-motion case is listed."""
    setup = load_setup(config)
    law, loop = _law(config), sampled_loop(config)
    delay = config_delay(config, loop) if delay is None else delay
    alpha = velocity_alpha(config)
    h, h_model = setup.rates.base_period, setup.rates.model_period
    ws = workspace(setup, loop)
    lines = [f'configuration: {config.source}; controller {law.name} ({law.summary})',
             f'base period {h * 1e3:g} ms, model period {h_model * 1e3:g} ms; joint inertia '
             f'range over the range of motion ({len(ws.poses)} poses), 150-200 lb x 50-75 in, '
             f'0-{5:g} kg payload; velocity '
             + ('exact' if alpha is None else
                f'estimated (filter {velocity_filter_text(config["/**"]["velocity_filter_hz"])})'),
             '|z| = largest closed-loop pole magnitude (stable < 1); margins: factors on all '
             'gains that keep every case stable']
    sections = loop.sections(ws, h, delay, alpha)
    if hasattr(loop, 'noise_lines'):
        # at the delay the configuration runs with, not the worst the loop is checked for
        sections.append(loop.noise_lines(_model_masses(setup), h,
                                         setup.command_delay().max_delay, alpha,
                                         config['plant_simulator']['encoder_bits']))
    if _runs_model(config):
        sections.append(_loop1_lines(config, h_model))
    all_stable = True
    for more, stable in sections:
        lines += [''] + more
        all_stable &= stable
    lines += ['', f'{law.name} loops: ' + ('all stable' if all_stable
                                           else 'UNSTABLE (see above)')]
    return lines, all_stable


def _model_masses(setup, count=8):
    """The model's mass matrices at `count` poses the protocol's scenarios pass through
    (their extremes and midpoints), for the noise figure."""
    poses = [q for name in ('sequential', 'simultaneous') for q in
             scenario(name).sample(np.linspace(0.0, scenario(name).duration, count // 2))[0]]
    return [setup.model.mass_matrix(q) for q in poses]


def _loop1_lines(config, h_model):
    mn = config['model_node']
    lines = [f'loop 1: reference model at the model rate ({h_model * 1e3:g} ms, '
             'constant-acceleration update)',
             f'{"joint":19s} {"Kp":>9s} {"Kv":>9s} {"|z|":>9s} {"margin":>15s}  verdict']
    stable = True
    for j, name in enumerate(JOINT_NAMES):
        r = stability.analyse_model(name, mn['kp'][j], mn['kv'][j], h_model)
        stable &= r.stable
        margin = f'x{r.lower_margin:.2g} .. x{r.gain_margin:.3g}' if r.stable else '-'
        lines.append(f'{name:19s} {mn["kp"][j]:9.4g} {mn["kv"][j]:9.4g} '
                     f'{max(r.cases.values()):9.4g} {margin:>15s}  '
                     + ('ok' if r.stable else 'UNSTABLE'))
    return lines, stable


def designed(config, delay=None):
    """Gains designed for the configuration's rates, delay (None: its own), velocity estimate
    and workspace, as parameter overrides: the joint law's own (its feedback, or the
    observer's bandwidth for its PD), and the reference model's where the law runs one."""
    setup = load_setup(config)
    loop = sampled_loop(config)
    delay = config_delay(config, loop) if delay is None else delay
    out = {'joint_controller': loop.design(workspace(setup, loop), setup.rates.base_period,
                                           delay, velocity_alpha(config))}
    if _runs_model(config):
        m_kp, m_kv, _omega = gain_design.design_model(setup.rates.model_period)
        out['model_node'] = {'kp': [float(f'{m_kp:.4g}')] * 7,
                             'kv': [float(f'{m_kv:.4g}')] * 7}
    return out

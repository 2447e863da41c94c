"""`exo-rmrctc gains`: discrete closed-loop poles and margins of a configuration's loops."""
import numpy as np

from exo_rmrctc.config import load_setup
from exo_rmrctc.core import gain_design
from exo_rmrctc.core import gains
from exo_rmrctc.core.hardware import filter_alpha
from exo_rmrctc.core.kinematics import JOINT_NAMES
from exo_rmrctc.core.trajectory import scenario


def workspace(setup):
    """gains.Workspace over the whole range of motion (gains.range_of_motion_poses), the
    configured trajectory and both protocol scenarios."""
    trajectories = [setup.trajectory, scenario('sequential'), scenario('simultaneous')]
    return gains.design_workspace(setup.model.subject, trajectories,
                                  poses=gains.range_of_motion_poses(),
                                  weighting=setup.config['joint_controller']['pid_inertia'])


def velocity_alpha(config):
    """The velocity filter gain of the configuration's encoder (None: exact velocity)."""
    p = config['plant_simulator']
    if p['velocity_filter_hz'] <= 0:
        return None
    return filter_alpha(p['velocity_filter_hz'], p['base_period_s'])


def config_delay(config):
    """The worst command delay (base periods) a configuration's loops must tolerate: its
    simulator's delay_periods, or the largest delay its delay_from bag measured."""
    return load_setup(config).command_delay().max_delay


def unstable_cases(config, ws, delay):
    """[(case, subject, pose q (7,) rad, gain factor, delay, |z|)] of every workspace case
    where the coupled loop 2 is unstable at nominal gains or within the gain margin (the
    margin only where the workspace asks for it)."""
    jc = config['joint_controller']
    h = config['/**']['base_period_s']
    alpha = velocity_alpha(config)
    nominal = set(ws.nominal)
    found = []
    for i, m_inv in enumerate(ws.inverse):
        for k in (1.0,) if i in nominal else (1.0 / gains.GAIN_MARGIN, 1.0, gains.GAIN_MARGIN):
            for d in range(delay + 1):
                r = gains.spectral_radius(gains.coupled_closed_loop(
                    k * np.asarray(jc['kp']), k * np.asarray(jc['ki']),
                    k * np.asarray(jc['kv']), m_inv, h, d, alpha))
                if r >= 1.0:
                    found.append((i, ws.subjects[i // len(ws.poses)],
                                  ws.poses[i % len(ws.poses)], k, d, r))
    return found


def _poles(a):
    z = np.linalg.eigvals(a)
    z = z[np.argsort(-np.abs(z))]
    return ', '.join(f'{v.real:.4f}{v.imag:+.4f}j' if abs(v.imag) > 1e-9 else f'{v.real:.4f}'
                     for v in z)


def pole_lines(config):
    """Every joint's discrete closed-loop poles, per loop and case (largest |z| first)."""
    setup = load_setup(config)
    h, h_model = setup.rates.base_period, setup.rates.model_period
    ws = workspace(setup)
    j_min, j_max = ws.j_min, ws.j_max
    jc, mn = config['joint_controller'], config['model_node']
    lines = ['', 'closed-loop poles z (loop 2 at J_min / J_max, delay 0; loop 1)']
    for j, name in enumerate(JOINT_NAMES):
        for label, jj in (('J_min', j_min[j]), ('J_max', j_max[j])):
            a = gains.pid_closed_loop(jc['kp'][j], jc['ki'][j], jc['kv'][j], jj, h, 0,
                                      velocity_alpha(config))
            lines.append(f'{name:19s} loop 2 {label}: {_poles(a)}')
        a = gains.model_closed_loop(mn['kp'][j], mn['kv'][j], h_model)
        lines.append(f'{name:19s} loop 1      : {_poles(a)}')
    return lines


def report(config, delay=None):
    """(lines of text, all_stable) for the configuration's three loops, the base-rate loops
    checked for command delays of 0..delay periods (None: the configuration's delay) with
    the configuration's velocity estimate; every unstable range-of-motion case is listed."""
    setup = load_setup(config)
    delay = config_delay(config) if delay is None else delay
    alpha = velocity_alpha(config)
    h, h_model = setup.rates.base_period, setup.rates.model_period
    ws = workspace(setup)
    lines = [f'configuration: {config.source}',
             f'base period {h * 1e3:g} ms, model period {h_model * 1e3:g} ms; joint inertia '
             f'range over the range of motion ({len(ws.poses)} poses), 150-200 lb x 50-75 in, '
             f'0-{5:g} kg payload; velocity '
             + ('exact' if alpha is None else
                f'estimated ({config["plant_simulator"]["velocity_filter_hz"]:g} Hz filter)'),
             '|z| = largest closed-loop pole magnitude (stable < 1); margins: factors on all '
             'gains that keep every case stable']
    all_stable = True
    for part in (_loop2_lines, _coupled_lines, _loop1_lines):
        more, stable = part(config, ws, h, h_model, delay, alpha)
        lines += [''] + more
        all_stable &= stable
    lines += [''] + _ctc_lines(config, h, delay)
    lines += ['', 'RMRCTC loops: ' + ('all stable' if all_stable else 'UNSTABLE (see above)')]
    return lines, all_stable


def _loop2_lines(config, ws, h, _h_model, delay, alpha):
    jc = config['joint_controller']
    lines = [f'loop 2: PID of Eq 54 at the base rate (J_min/J_max x delay 0..{delay} samples)',
             f'{"joint":19s} {"J_min":>7s} {"J_max":>7s} {"Kp":>9s} {"Ki":>9s} {"Kv":>8s} '
             f'{"|z| worst":>9s} {"margin":>15s}  verdict']
    stable = True
    for j, name in enumerate(JOINT_NAMES):
        r = gains.analyse_pid(name, jc['kp'][j], jc['ki'][j], jc['kv'][j], ws.j_min[j],
                              ws.j_max[j], h, delay, alpha)
        stable &= r.stable
        lines.append(f'{name:19s} {ws.j_min[j]:7.4f} {ws.j_max[j]:7.3f} {jc["kp"][j]:9.4g} '
                     f'{jc["ki"][j]:9.4g} {jc["kv"][j]:8.4g} {max(r.cases.values()):9.4g} '
                     f'{_margin(r):>15s}  {_verdict(r)}')
    return lines, stable


def _coupled_lines(config, ws, h, _h_model, delay, alpha):
    jc = config['joint_controller']
    c = gains.coupled_check(jc['kp'], jc['ki'], jc['kv'], ws, h, delay, alpha)
    lines = [f'loop 2, all joints at once: the coupled loop through M(q) over '
             f'{len(ws.mass_matrices)} subject x pose cases, gains x {1 / gains.GAIN_MARGIN:g}..'
             f'{gains.GAIN_MARGIN:g}, delay 0..{delay}',
             f'worst |z| {c.radius:.6g} (case {c.pose}, gains x {c.factor:g}, delay {c.delay}, '
             f'{c.frequency / (2 * np.pi):.3g} Hz; mode '
             + ' '.join(f'{v:.2f}' for v in c.mode) + ')  '
             + ('ok' if c.stable else 'UNSTABLE')]
    if not c.stable:
        cases = unstable_cases(config, ws, delay)
        lines += [f'{len(cases)} unstable cases (subject, pose in deg, gains x, delay, |z|):']
        lines += [f'  {subject}: ' + ' '.join(f'{v:.0f}' for v in np.degrees(q))
                  + f'  x{k:g} delay {d}  |z| {r:.4f}'
                  for _i, subject, q, k, d, r in cases[:50]]
        if len(cases) > 50:
            lines.append(f'  ... and {len(cases) - 50} more')
    return lines, c.stable


def _loop1_lines(config, _ws, _h, h_model, _delay, _alpha):
    mn = config['model_node']
    lines = [f'loop 1: reference model at the model rate ({h_model * 1e3:g} ms, '
             'constant-acceleration update)',
             f'{"joint":19s} {"Kp":>9s} {"Kv":>9s} {"|z|":>9s} {"margin":>15s}  verdict']
    stable = True
    for j, name in enumerate(JOINT_NAMES):
        r = gains.analyse_model(name, mn['kp'][j], mn['kv'][j], h_model)
        stable &= r.stable
        lines.append(f'{name:19s} {mn["kp"][j]:9.4g} {mn["kv"][j]:9.4g} '
                     f'{max(r.cases.values()):9.4g} {_margin(r):>15s}  {_verdict(r)}')
    return lines, stable


def _ctc_lines(config, h, delay):
    ctc = config['ctc']
    lines = [f'CTC (offline baseline) at the base rate, delay 0..{delay} samples',
             f'{"joint":19s} {"Kp":>9s} {"Kv":>9s} {"|z| worst":>9s} {"margin":>15s}  verdict']
    for j, name in enumerate(JOINT_NAMES):
        r = gains.analyse_pd(name, ctc['kp'][j], ctc['kv'][j], h, tuple(range(delay + 1)))
        lines.append(f'{name:19s} {ctc["kp"][j]:9.4g} {ctc["kv"][j]:9.4g} '
                     f'{max(r.cases.values()):9.4g} {_margin(r):>15s}  {_verdict(r)}')
    return lines


def designed(config, delay=None):
    """Designed gains for the configuration's rates, delay (None: its own), velocity estimate
    and workspace, as parameter overrides."""
    setup = load_setup(config)
    delay = config_delay(config) if delay is None else delay
    return gain_design.design_all(workspace(setup), setup.rates.base_period,
                            setup.rates.model_period, delay=delay,
                            velocity_alpha=velocity_alpha(config))


def _margin(r):
    if not r.stable:
        return '-'
    return f'x{r.lower_margin:.2g} .. x{r.gain_margin:.3g}'


def _verdict(r):
    return 'ok' if r.stable else 'UNSTABLE'

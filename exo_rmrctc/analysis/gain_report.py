"""`exo-rmrctc gains`: discrete closed-loop poles and margins of a configuration's loops."""
import numpy as np

from exo_rmrctc.config import load_setup
from exo_rmrctc.core.tuning import design as gain_design
from exo_rmrctc.core.tuning import stability
from exo_rmrctc.core.control.laws import kind
from exo_rmrctc.core.discrete import filter_alpha
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.trajectory import scenario


def workspace(setup):
    """stability.Workspace over the whole range of motion (stability.range_of_motion_poses), the
    configured trajectory and both protocol scenarios, for the configuration's controller:
    its PID's torque on M(q), or an inertia-weighted one's acceleration on M_model^-1 M(q);
    the observer's over the payloads each entered into the model (stability.observer_workspace),
    on the corners of the range of motion, as its larger loop costs more per case."""
    trajectories = [setup.trajectory, scenario('sequential'), scenario('simultaneous')]
    law = kind(setup.config['/**']['controller'])
    person = _person(setup)
    if law.observer:
        return stability.observer_workspace(person, trajectories,
                                        poses=stability.range_of_motion_poses(levels=2))
    return stability.design_workspace(person, trajectories,
                                      poses=stability.range_of_motion_poses(),
                                  weighting='model' if law.weighted else 'none')


def _person(setup):
    """The model's person, without the payload it was told of."""
    from exo_rmrctc.core.run_setup import model_subject
    return model_subject(setup.config['/**'])


def pid(config):
    """(kp, ki, kv) arrays of the configuration's controller's feedback."""
    return kind(config['/**']['controller']).pid_gains(config['joint_controller'])


def velocity_alpha(config):
    """The velocity filter gain of the configuration's encoder (None: exact velocity)."""
    p = config['/**']
    if p['velocity_filter_hz'] <= 0:
        return None
    return filter_alpha(p['velocity_filter_hz'], p['base_period_s'])


def config_delay(config):
    """The worst command delay (base periods) a configuration's loops must tolerate: its
    plant's delay_periods, or the largest delay its delay_from bag measured; for the
    observer's loop at least stability.OBSERVER_DELAY, which it is designed for."""
    if kind(config['/**']['controller']).observer:
        return max(load_setup(config).command_delay().max_delay, stability.OBSERVER_DELAY)
    return load_setup(config).command_delay().max_delay


def unstable_cases(config, ws, delay):
    """[(case, subject, pose q (7,) rad, gain factor, delay, |z|)] of every workspace case
    where the coupled loop 2 is unstable at nominal gains or within the gain margin (the
    margin only where the workspace asks for it)."""
    kp, ki, kv = pid(config)
    h = config['/**']['base_period_s']
    alpha = velocity_alpha(config)
    observer = _observer(config)
    nominal = set(ws.nominal)
    found = []
    for i, m_inv in enumerate(ws.inverse):
        margin = stability.GAIN_MARGIN
        for k in (1.0,) if i in nominal else (1.0 / margin, 1.0, margin):
            for d in range(delay + 1):
                r = stability.coupled_worst(k * kp, k * ki, k * kv, [m_inv], h, [d],
                                        factors=(1.0,), velocity_alpha=alpha,
                                        observer=observer).radius
                if r >= 1.0:
                    found.append((i, ws.subjects[i // len(ws.poses)],
                                  ws.poses[i % len(ws.poses)], k, d, r))
    return found


def _observer(config):
    """coupled_closed_loop's observer of the configuration's controller, or None."""
    jc = config['joint_controller']
    if not kind(config['/**']['controller']).observer:
        return None
    return stability.observer_args(jc['observer_hz'], config['/**']['base_period_s'],
                               jc['observer_delay_periods'])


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
    (kp, ki, kv), mn = pid(config), config['model_node']
    lines = ['', 'closed-loop poles z (loop 2 at J_min / J_max, delay 0; loop 1)']
    for j, name in enumerate(JOINT_NAMES):
        for label, jj in (('J_min', j_min[j]), ('J_max', j_max[j])):
            a = stability.pid_closed_loop(kp[j], ki[j], kv[j], jj, h, 0, velocity_alpha(config))
            lines.append(f'{name:19s} loop 2 {label}: {_poles(a)}')
        a = stability.model_closed_loop(mn['kp'][j], mn['kv'][j], h_model)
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
    law = kind(config['/**']['controller'])
    lines = [f'configuration: {config.source}; controller {law.name} ({law.summary})',
             f'base period {h * 1e3:g} ms, model period {h_model * 1e3:g} ms; joint inertia '
             f'range over the range of motion ({len(ws.poses)} poses), 150-200 lb x 50-75 in, '
             f'0-{5:g} kg payload; velocity '
             + ('exact' if alpha is None else
                f'estimated ({config["/**"]["velocity_filter_hz"]:g} Hz filter)'),
             '|z| = largest closed-loop pole magnitude (stable < 1); margins: factors on all '
             'gains that keep every case stable']
    all_stable = True
    parts = ((_ctc_lines,) if law.computed_torque else
             (_observer_lines, _loop1_lines) if law.observer else
             (_loop2_lines, _coupled_lines, _loop1_lines))
    for part in parts:
        more, stable = part(config, ws, h, h_model, delay, alpha)
        lines += [''] + more
        all_stable &= stable
    lines += ['', f'{law.name} loops: ' + ('all stable' if all_stable
                                           else 'UNSTABLE (see above)')]
    return lines, all_stable


def _loop2_lines(config, ws, h, _h_model, delay, alpha):
    kp, ki, kv = pid(config)
    lines = [f'loop 2: the PID at the base rate (J_min/J_max x delay 0..{delay} samples)',
             f'{"joint":19s} {"J_min":>7s} {"J_max":>7s} {"Kp":>9s} {"Ki":>9s} {"Kv":>8s} '
             f'{"|z| worst":>9s} {"margin":>15s}  verdict']
    stable = True
    for j, name in enumerate(JOINT_NAMES):
        r = stability.analyse_pid(name, kp[j], ki[j], kv[j], ws.j_min[j], ws.j_max[j], h, delay,
                              alpha)
        stable &= r.stable
        lines.append(f'{name:19s} {ws.j_min[j]:7.4f} {ws.j_max[j]:7.3f} {kp[j]:9.4g} '
                     f'{ki[j]:9.4g} {kv[j]:8.4g} {max(r.cases.values()):9.4g} '
                     f'{_margin(r):>15s}  {_verdict(r)}')
    return lines, stable


def _observer_lines(config, ws, h, _h_model, delay, alpha):
    jc = config['joint_controller']
    kp, _ki, kv = pid(config)
    design, wider = stability.observer_check(kp, kv, jc['observer_hz'],
                                         jc['observer_delay_periods'], ws, h, alpha, delay)
    stable = design.stable and wider.stable
    lines = [f'loop 2 with the observer ({jc["observer_hz"]:g} Hz, assuming '
             f'{jc["observer_delay_periods"]} periods of delay): the coupled loop over '
             f'{len(ws.mass_matrices)} subject x payload x pose cases (payloads '
             f'{", ".join(f"{p:g}" for p in stability.OBSERVER_PAYLOADS_KG)} kg, entered into the '
             f'model), delay 0..{delay}']
    for label, c in ((f'gains x {1 / stability.GAIN_MARGIN:g}..{stability.GAIN_MARGIN:g} on the '
                      'tuned subject', design),
                     (f'bandwidth x {stability.OBSERVER_MARGIN:g} '
                      f'({stability.OBSERVER_MARGIN * jc["observer_hz"]:g} Hz)', wider)):
        p = c.pose
        lines.append(f'{label}: worst |z| {c.radius:.6g} ({ws.subjects[p // len(ws.poses)]}, '
                     f'pose {p % len(ws.poses)}, gains x {c.factor:g}, delay {c.delay}, '
                     f'{c.frequency / (2 * np.pi):.3g} Hz)  ' + ('ok' if c.stable
                                                                  else 'UNSTABLE'))
    return lines, stable


def _coupled_lines(config, ws, h, _h_model, delay, alpha):
    kp, ki, kv = pid(config)
    c = stability.coupled_check(kp, ki, kv, ws, h, delay, alpha)
    lines = [f'loop 2, all joints at once: the coupled loop through M(q) over '
             f'{len(ws.mass_matrices)} subject x pose cases, gains x '
             f'{1 / stability.GAIN_MARGIN:g}..'
             f'{stability.GAIN_MARGIN:g}, delay 0..{delay}',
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
        r = stability.analyse_model(name, mn['kp'][j], mn['kv'][j], h_model)
        stable &= r.stable
        lines.append(f'{name:19s} {mn["kp"][j]:9.4g} {mn["kv"][j]:9.4g} '
                     f'{max(r.cases.values()):9.4g} {_margin(r):>15s}  {_verdict(r)}')
    return lines, stable


def _ctc_lines(config, _ws, h, _h_model, delay, _alpha):
    jc = config['joint_controller']
    lines = [f'CTC at the base rate, delay 0..{delay} samples (exact linearisation)',
             f'{"joint":19s} {"Kp":>9s} {"Kv":>9s} {"|z| worst":>9s} {"margin":>15s}  verdict']
    stable = True
    for j, name in enumerate(JOINT_NAMES):
        r = stability.analyse_pd(name, jc['ctc_kp'][j], jc['ctc_kv'][j], h,
                             tuple(range(delay + 1)))
        stable &= r.stable
        lines.append(f'{name:19s} {jc["ctc_kp"][j]:9.4g} {jc["ctc_kv"][j]:9.4g} '
                     f'{max(r.cases.values()):9.4g} {_margin(r):>15s}  {_verdict(r)}')
    return lines, stable


def designed(config, delay=None):
    """Designed gains for the configuration's rates, delay (None: its own), velocity estimate
    and workspace, as parameter overrides: Eq 54's PID, the reference model and CTC, and for
    rmrctc-observer the observer's bandwidth for its PD."""
    setup = load_setup(config)
    delay = config_delay(config) if delay is None else delay
    jc = config['joint_controller']
    if kind(config['/**']['controller']).observer:
        kp, _ki, kv = pid(config)
        hz = gain_design.design_observer(kp, kv, jc['observer_delay_periods'],
                                         workspace(setup), setup.rates.base_period,
                                         velocity_alpha(config), delay)
        return {'joint_controller': {'observer_hz': hz}}
    out = gain_design.design_all(workspace(setup), setup.rates.base_period,
                                 setup.rates.model_period, delay=delay,
                                 velocity_alpha=velocity_alpha(config))
    ctc = out.pop('ctc')
    if kind(config['/**']['controller']).weighted:
        pid_part = out.pop('joint_controller')
        out['joint_controller'] = {f'weighted_{k}': v for k, v in pid_part.items()}
    out.setdefault('joint_controller', {}).update(ctc_kp=ctc['kp'], ctc_kv=ctc['kv'])
    return out


def _margin(r):
    if not r.stable:
        return '-'
    return f'x{r.lower_margin:.2g} .. x{r.gain_margin:.3g}'


def _verdict(r):
    return 'ok' if r.stable else 'UNSTABLE'

"""Each joint law's loop as the stability analysis sees it: the sampled closed loop a law
provides (core/control/law.JointLaw.sampled_loop), with its workspace, its checks as report
sections, its designed gains and its poles.

Three structures cover the laws of core/control/laws.py: the decentralised PID on M(q), with
its output a torque or an acceleration through the model's mass matrix (PidLoop); the
inertia-weighted PD with the disturbance observer (ObserverLoop); and CTC, a PD on a unit
double integrator after exact linearisation (ComputedTorqueLoop). A new law whose loop is
one of them returns it with its own gains; analysis/gain_report.py formats whichever it gets.

Each section is (lines of text, stable). h is the base period (s), delay the largest command
delay checked (base periods), velocity_alpha the encoder's velocity filter gain (None:
exact velocity).
"""
import numpy as np

from exo_rmrctc.core.discrete import joint_velocity_alpha
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.tuning import design
from exo_rmrctc.core.tuning import noise
from exo_rmrctc.core.tuning import stability
from exo_rmrctc.core.tuning import workspace as spaces

__all__ = ['PidLoop', 'ObserverLoop', 'ComputedTorqueLoop', 'observer_check', 'pole_text']


def _margin(r):
    return f'x{r.lower_margin:.2g} .. x{r.gain_margin:.3g}' if r.stable else '-'


def _verdict(stable):
    return 'ok' if stable else 'UNSTABLE'


def _rounded(x):
    return [float(f'{v:.4g}') for v in x]


def _named(names, values):
    """{parameter: list of 7} for the gains a law's row names (None: a gain it has not)."""
    return {name: _rounded(v) for name, v in zip(names, values) if name}


class PidLoop:
    """Eq 54's decentralised PID at the base rate (ki zero: a PD) on the coupled leg: the
    PID's torque on M(q) (weighting 'none'), or its acceleration through the model's mass
    matrix, on M_model^-1 M(q) ('model'). names : the joint_controller parameters of kp, ki,
    kv (the law's row's gains)."""

    least_delay = 0

    def __init__(self, kp, ki, kv, weighting='none', names=('kp', 'ki', 'kv')):
        self.kp, self.ki, self.kv = (np.asarray(x, dtype=float) for x in (kp, ki, kv))
        self.weighting, self.names = weighting, tuple(names)

    def workspace(self, person, trajectories):
        return spaces.design_workspace(person, trajectories,
                                       poses=spaces.range_of_motion_poses(),
                                       weighting=self.weighting)

    def sections(self, ws, h, delay, velocity_alpha):
        return [self._joint_lines(ws, h, delay, velocity_alpha),
                self._coupled_lines(ws, h, delay, velocity_alpha)]

    def _joint_lines(self, ws, h, delay, alpha):
        lines = [f'loop 2: the PID at the base rate (J_min/J_max x delay 0..{delay} samples)',
                 f'{"joint":19s} {"J_min":>7s} {"J_max":>7s} {"Kp":>9s} {"Ki":>9s} '
                 f'{"Kv":>8s} {"|z| worst":>9s} {"margin":>15s}  verdict']
        stable = True
        for j, name in enumerate(JOINT_NAMES):
            kp, ki, kv = self.kp[j], self.ki[j], self.kv[j]
            r = stability.analyse_pid(name, kp, ki, kv, ws.j_min[j], ws.j_max[j], h, delay,
                                      joint_velocity_alpha(alpha, j))
            stable &= r.stable
            lines.append(f'{name:19s} {ws.j_min[j]:7.4f} {ws.j_max[j]:7.3f} {kp:9.4g} '
                         f'{ki:9.4g} {kv:8.4g} {max(r.cases.values()):9.4g} '
                         f'{_margin(r):>15s}  {_verdict(r.stable)}')
        return lines, stable

    def _coupled_lines(self, ws, h, delay, alpha):
        c = stability.coupled_check(self.kp, self.ki, self.kv, ws, h, delay, alpha)
        margin = stability.GAIN_MARGIN
        lines = [f'loop 2, all joints at once: the coupled loop through M(q) over '
                 f'{len(ws.mass_matrices)} subject x pose cases, gains x {1 / margin:g}..'
                 f'{margin:g}, delay 0..{delay}',
                 f'worst |z| {c.radius:.6g} (case {c.pose}, gains x {c.factor:g}, delay '
                 f'{c.delay}, {c.frequency / (2 * np.pi):.3g} Hz; mode '
                 + ' '.join(f'{v:.2f}' for v in c.mode) + ')  ' + _verdict(c.stable)]
        if not c.stable:
            cases = self.unstable_cases(ws, h, delay, alpha)
            lines += [f'{len(cases)} unstable cases (subject, pose in deg, gains x, delay, '
                      '|z|):']
            lines += [f'  {subject}: ' + ' '.join(f'{v:.0f}' for v in np.degrees(q))
                      + f'  x{k:g} delay {d}  |z| {r:.4f}'
                      for _i, subject, q, k, d, r in cases[:50]]
            if len(cases) > 50:
                lines.append(f'  ... and {len(cases) - 50} more')
        return lines, c.stable

    def unstable_cases(self, ws, h, delay, alpha, observer=None):
        """[(case, subject, pose q (7,) rad, gain factor, delay, |z|)] of every workspace case
        where the coupled loop is unstable at nominal gains or within the gain margin (the
        margin only where the workspace asks for it)."""
        nominal, margin = set(ws.nominal), stability.GAIN_MARGIN
        found = []
        for i, m_inv in enumerate(ws.inverse):
            for k in (1.0,) if i in nominal else (1.0 / margin, 1.0, margin):
                for d in range(delay + 1):
                    r = stability.coupled_worst(k * self.kp, k * self.ki, k * self.kv,
                                                [m_inv], h, [d], factors=(1.0,),
                                                velocity_alpha=alpha,
                                                observer=observer).radius
                    if r >= 1.0:
                        found.append((i, ws.subjects[i // len(ws.poses)],
                                      ws.poses[i % len(ws.poses)], k, d, r))
        return found

    def design(self, ws, h, delay, velocity_alpha):
        """The coupled design's gains for the workspace, under the law's parameter names. The
        design places a PID's triple pole: a PD (a row without ki) has none here."""
        if not self.names[1]:
            raise ValueError(f"the PID design needs an integral gain: choose a PD's gains by "
                             f'hand and check them (gains: {self.names})')
        kp, ki, kv = design.design_coupled(ws.j_min, ws.j_max, ws.inverse, h, delay=delay,
                                           nominal=ws.nominal, velocity_alpha=velocity_alpha)
        return _named(self.names, (kp, ki, kv))

    def _observer(self, h):
        """coupled_closed_loop's observer (None: the PID has none)."""
        return None

    def noise_lines(self, masses, h, delay, velocity_alpha, bits):
        """The encoder's quantization through the loop (core/tuning/noise.py) on the model's
        own leg at each of its mass matrices `masses` (the worst of them per joint), with the
        command delay the configuration runs with (at least one period): the torque
        command's noise and its step per period, RMS, N m."""
        if not bits:
            return ['encoder quantization: none (exact positions)'], True
        worst = None
        for m in masses:
            torque = m if self.weighting == 'model' else np.eye(len(m))
            plant = np.eye(len(m)) if self.weighting == 'model' else np.linalg.inv(m)
            g = noise.noise_gain(self.kp, self.ki, self.kv, plant, torque, h, max(delay, 1),
                                 velocity_alpha, self._observer(h), bits)
            worst = g if worst is None else noise.NoiseGain(
                np.maximum(worst.torque_rms, g.torque_rms),
                np.maximum(worst.step_rms, g.step_rms))
        lines = [f'encoder quantization ({bits} bits, {noise.quantum(bits):.3g} rad) to the '
                 f'torque, RMS over {len(masses)} poses of the model, delay {max(delay, 1)}:',
                 f'{"joint":19s} {"noise N m":>10s} {"step N m":>9s}']
        lines += [f'{name:19s} {worst.torque_rms[j]:10.3g} {worst.step_rms[j]:9.3g}'
                  for j, name in enumerate(JOINT_NAMES)]
        return lines, True

    def pole_lines(self, ws, h, velocity_alpha):
        """Each joint's loop 2 poles at J_min and J_max, delay 0 (largest |z| first)."""
        lines = []
        for j, name in enumerate(JOINT_NAMES):
            for label, jj in (('J_min', ws.j_min[j]), ('J_max', ws.j_max[j])):
                a = stability.pid_closed_loop(self.kp[j], self.ki[j], self.kv[j], jj, h, 0,
                                              joint_velocity_alpha(velocity_alpha, j))
                lines.append(f'{name:19s} loop 2 {label}: {pole_text(a)}')
        return lines


def observer_check(kp, kv, observer_hz, observer_delay, workspace, h, velocity_alpha,
                   delay=stability.OBSERVER_DELAY, margin=stability.OBSERVER_MARGIN, order=1):
    """(stability.CoupledReport at the design, one at margin x the bandwidth) of the
    observer's coupled loop over the workspace and delays 0..delay: gains x [1/GAIN_MARGIN,
    GAIN_MARGIN] on the tuned subject, nominal on the others; the bandwidth's margin at
    nominal gains. order : its Q filter's."""
    zero = np.zeros(len(kp))
    delays = range(int(delay) + 1)
    checked = stability.coupled_worst(
        kp, zero, kv, workspace.inverse, h, delays, nominal=workspace.nominal,
        velocity_alpha=velocity_alpha,
        observer=stability.observer_args(observer_hz, h, observer_delay, order),
        label=f'the observer at {observer_hz:g} Hz')
    wider = stability.coupled_worst(
        kp, zero, kv, workspace.inverse, h, delays, factors=(1.0,),
        velocity_alpha=velocity_alpha,
        observer=stability.observer_args(margin * observer_hz, h, observer_delay, order),
        label=f'the observer at {margin:g} x its bandwidth')
    return checked, wider


class ObserverLoop(PidLoop):
    """The inertia-weighted PD with the disturbance observer of observer_hz Hz assuming
    observer_delay periods (rmrctc-observer), checked over the payloads the observer's
    workspace enters into the model; designed and checked for at least
    stability.OBSERVER_DELAY periods of delay. Its design is the observer's bandwidth."""

    least_delay = stability.OBSERVER_DELAY

    def __init__(self, kp, kv, observer_hz, observer_delay, names=('kp', None, 'kv'), order=1):
        super().__init__(kp, np.zeros(len(kp)), kv, 'model', names)
        self.observer_hz, self.observer_delay = float(observer_hz), int(observer_delay)
        self.order = int(order)

    def _observer(self, h):
        return stability.observer_args(self.observer_hz, h, self.observer_delay, self.order)

    def workspace(self, person, trajectories):
        # the corners of the range of motion: the observer's larger loop costs more per case
        return spaces.observer_workspace(person, trajectories,
                                         poses=spaces.range_of_motion_poses(levels=2))

    def sections(self, ws, h, delay, velocity_alpha):
        checked, wider = observer_check(self.kp, self.kv, self.observer_hz,
                                        self.observer_delay, ws, h, velocity_alpha, delay,
                                        order=self.order)
        margin, band = stability.GAIN_MARGIN, stability.OBSERVER_MARGIN
        lines = [f'loop 2 with the observer ({self.observer_hz:g} Hz, order {self.order}, '
                 f'assuming {self.observer_delay} periods of delay): the coupled loop over '
                 f'{len(ws.mass_matrices)} subject x payload x pose cases (payloads '
                 f'{", ".join(f"{p:g}" for p in spaces.OBSERVER_PAYLOADS_KG)} kg, entered into '
                 f'the model), delay 0..{delay}']
        for label, c in ((f'gains x {1 / margin:g}..{margin:g} on the tuned subject', checked),
                         (f'bandwidth x {band:g} ({band * self.observer_hz:g} Hz)', wider)):
            p = c.pose
            lines.append(f'{label}: worst |z| {c.radius:.6g} '
                         f'({ws.subjects[p // len(ws.poses)]}, pose {p % len(ws.poses)}, '
                         f'gains x {c.factor:g}, delay {c.delay}, '
                         f'{c.frequency / (2 * np.pi):.3g} Hz)  ' + _verdict(c.stable))
        return [(lines, checked.stable and wider.stable)]

    def design(self, ws, h, delay, velocity_alpha):
        hz = design.design_observer(self.kp, self.kv, self.observer_delay, ws, h,
                                    velocity_alpha, delay, order=self.order)
        return {'observer_hz': hz}


class ComputedTorqueLoop:
    """CTC at the base rate: after exact linearisation a PD (kp 1/s^2, kv 1/s) on a unit
    double integrator per joint, for each command delay."""

    least_delay = 0

    def __init__(self, kp, kv, names=('kp', None, 'kv')):
        self.kp, self.kv = np.asarray(kp, dtype=float), np.asarray(kv, dtype=float)
        self.names = tuple(names)

    def workspace(self, person, trajectories):
        # CTC's loop does not depend on the inertia; the workspace only heads the report
        return spaces.design_workspace(person, trajectories,
                                       poses=spaces.range_of_motion_poses())

    def sections(self, ws, h, delay, velocity_alpha):
        lines = [f'CTC at the base rate, delay 0..{delay} samples (exact linearisation)',
                 f'{"joint":19s} {"Kp":>9s} {"Kv":>9s} {"|z| worst":>9s} {"margin":>15s}  '
                 'verdict']
        stable = True
        for j, name in enumerate(JOINT_NAMES):
            r = stability.analyse_pd(name, self.kp[j], self.kv[j], h, tuple(range(delay + 1)),
                                     joint_velocity_alpha(velocity_alpha, j))
            stable &= r.stable
            lines.append(f'{name:19s} {self.kp[j]:9.4g} {self.kv[j]:9.4g} '
                         f'{max(r.cases.values()):9.4g} {_margin(r):>15s}  '
                         f'{_verdict(r.stable)}')
        return [(lines, stable)]

    def design(self, ws, h, delay, velocity_alpha):
        pds = [design.design_pd(h, delay=delay,
                                velocity_alpha=joint_velocity_alpha(velocity_alpha, j))
               for j in range(len(JOINT_NAMES))]
        return _named(self.names, ([pd[0] for pd in pds], None, [pd[1] for pd in pds]))

    def pole_lines(self, ws, h, velocity_alpha):
        return [f'{name:19s} loop 2 CTC  : '
                f'{pole_text(stability.model_closed_loop(self.kp[j], self.kv[j], h))}'
                for j, name in enumerate(JOINT_NAMES)]


def pole_text(a):
    """The eigenvalues of a closed-loop matrix a as text, largest |z| first."""
    z = np.linalg.eigvals(a)
    z = z[np.argsort(-np.abs(z))]
    return ', '.join(f'{v.real:.4f}{v.imag:+.4f}j' if abs(v.imag) > 1e-9 else f'{v.real:.4f}'
                     for v in z)

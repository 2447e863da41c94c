"""Gains for the sampled loops, designed and checked in discrete time (docs/gains.md).

The paper argues stability in continuous time (Tables 3-4: any positive gains). The loops
actually run sampled, with the torque held over each period (zero-order hold) and, in real-time
operation, up to one sample of delay between the measurement and the command taking effect.
Here each loop is written as the exact discrete closed loop it is:

* Loop 2 (PID of Eq 54 at the base rate) on one joint seen as an inertia J (the diagonal of
  M(q), over a range [J_min, J_max] across the workspace and subjects): states (position error,
  velocity error, integral[, held command]), the integral as the controller updates it.
* Loop 1 (the reference model at the model rate): the model's error dynamics under its
  constant-acceleration update, ``e+ = e + h e_dot + a h^2 / 2``, ``e_dot+ = e_dot + a h``,
  ``a = -Kp e - Kv e_dot``.
* CTC at the base rate: after exact linearisation the same double integrator with J = 1.

A design is *stable* for a case when every closed-loop pole has |z| < 1. The robust design
asks for stability with every gain multiplied by anything in [1/2, 2] (a gain margin of 2,
which also covers a factor-2 error in J), at J_min and J_max, with and without the delay;
the bandwidth omega of a triple (PID) or double (PD) real pole is then the largest for which
all those cases are stable (bisection).
"""
from dataclasses import dataclass
import math

import numpy as np

__all__ = ['pid_closed_loop', 'model_closed_loop', 'spectral_radius', 'design_pid',
           'design_pd', 'design_model', 'JointReport', 'analyse_pid', 'analyse_pd',
           'analyse_model', 'inertia_ranges', 'GAIN_MARGIN']

GAIN_MARGIN = 2.0
# Worst command delay (base periods) the base-rate loops must tolerate: 1 for the shipped
# defaults (offline, lockstep, quiet hosts); REALTIME_DELAY for config/realtime.yaml, since
# real-time runs of the graph on the 2-core target see commands up to a few ms late.
DESIGN_DELAY = 1
REALTIME_DELAY = 8
# Designs use this fraction of the largest robust bandwidth, so that rounded gains keep the
# full margin.
SAFETY = 0.9


def pid_closed_loop(kp, ki, kv, inertia, h, delay):
    """Closed-loop matrix of the sampled PID on an inertia, the command taking effect `delay`
    periods after the state it was computed from (0: within the same period)."""
    j = float(inertia)
    d = int(delay)
    if d < 0:
        raise ValueError(f'delay must be >= 0 samples (delay: {delay})')
    # states: p (plant position error, rad), w (rad/s), z (integral before this step), then
    # the commands computed 1..d steps ago; u = kp e + ki (z + h e) + kv e_dot, e = -p.
    u_row = np.array([-kp - ki * h, -kv, ki])
    n = 3 + d
    a = np.zeros((n, n))
    a[0, :3] = [1.0, h, 0.0]
    a[1, :3] = [0.0, 1.0, 0.0]
    a[2, :3] = [-h, 0.0, 1.0]
    if d == 0:
        a[0, :3] += (h * h / (2 * j)) * u_row
        a[1, :3] += (h / j) * u_row
        return a
    a[0, n - 1] = h * h / (2 * j)    # the oldest held command acts over this period
    a[1, n - 1] = h / j
    a[3, :3] = u_row                 # the command computed now ...
    for i in range(4, n):            # ... ages by one period per step
        a[i, i - 1] = 1.0
    return a


def model_closed_loop(kp, kv, h, delay=0):
    """Error dynamics of the reference model (loop 1) or of CTC per period h, the computed
    acceleration taking effect `delay` periods late."""
    d = int(delay)
    if d < 0:
        raise ValueError(f'delay must be >= 0 samples (delay: {delay})')
    if d == 0:
        return np.array([[1.0 - 0.5 * h * h * kp, h - 0.5 * h * h * kv],
                         [-h * kp, 1.0 - h * kv]])
    n = 2 + d
    a = np.zeros((n, n))
    a[0, :2] = [1.0, h]
    a[1, :2] = [0.0, 1.0]
    a[0, n - 1] = 0.5 * h * h
    a[1, n - 1] = h
    a[2, :2] = [-kp, -kv]
    for i in range(3, n):
        a[i, i - 1] = 1.0
    return a


def spectral_radius(a):
    return float(np.max(np.abs(np.linalg.eigvals(a))))


def _robustly_stable(matrices_for):
    for k in (1.0 / GAIN_MARGIN, 1.0, GAIN_MARGIN):
        for a in matrices_for(k):
            if spectral_radius(a) >= 1.0:
                return False
    return True


def _bisect(stable_at, lo=0.1, hi=5000.0, iterations=40):
    if not stable_at(lo):
        raise ValueError(f'no stable design even at omega = {lo} rad/s')
    if stable_at(hi):
        return hi
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable_at(mid) else (lo, mid)
    return lo


def pid_gains(omega, inertia):
    """Triple real pole at -omega for an inertia: (kp, ki, kv)."""
    return 3 * inertia * omega ** 2, inertia * omega ** 3, 3 * inertia * omega


def design_pid(j_min, j_max, h, delay=DESIGN_DELAY, omega_max=math.inf, grid=16):
    """(kp, ki, kv, omega, j_design) for one joint, robust over [J_min, J_max].

    The gains place a triple pole at -omega for a design inertia J_d in [J_min, J_max]; J_d is
    chosen on a log grid to maximise ki = J_d omega^3, the loop's stiffness against slow
    disturbances (friction, Coriolis, model error), omega being the largest robustly stable
    bandwidth for that J_d.
    """
    best = None
    for j_d in np.geomspace(j_min, j_max, grid) if j_max > j_min else [j_min]:
        def mats(omega, j_d=j_d):
            kp, ki, kv = pid_gains(omega, j_d)
            return lambda k: [pid_closed_loop(k * kp, k * ki, k * kv, jj, h, d)
                              for jj in (j_min, j_max) for d in range(delay + 1)]
        try:
            omega = min(_bisect(lambda w: _robustly_stable(mats(w))), omega_max)
        except ValueError:
            continue
        if best is None or j_d * omega ** 3 > best[1] * best[0] ** 3:
            best = (omega, j_d)
    if best is None:
        raise ValueError(f'no robustly stable PID for J in [{j_min}, {j_max}] at h = {h}')
    omega, j_d = best[0] * SAFETY, best[1]
    return (*pid_gains(omega, j_d), omega, j_d)


def design_pd(h, delay=DESIGN_DELAY, omega_max=math.inf):
    """(kp, kv, omega) of a critically damped PD on a unit double integrator (CTC)."""
    def stable(omega):
        return _robustly_stable(lambda k: [model_closed_loop(k * omega ** 2, k * 2 * omega, h, d)
                                           for d in range(delay + 1)])
    omega = min(_bisect(stable) * SAFETY, omega_max)
    return omega ** 2, 2 * omega, omega


def design_model(h, omega_max=math.inf):
    """(kp, kv, omega) of loop 1: critically damped, robust to gain x [1/2, 2], no delay."""
    return design_pd(h, delay=0, omega_max=omega_max)


@dataclass
class JointReport:
    """Discrete stability of one joint's loop: worst |z| per case and the gain margin."""

    joint: str
    gains: tuple
    cases: dict          # label -> spectral radius
    gain_margin: float   # largest k with the loop stable for all gains x [1, k] (worst case)
    lower_margin: float  # smallest k with the loop stable for all gains x [k, 1]

    @property
    def stable(self):
        return all(r < 1.0 for r in self.cases.values())


def _margins(stable_k):
    """Gain margins by bisection on a gain multiplier k (stable_k(1) decides the nominal)."""
    if not stable_k(1.0):
        return 0.0, math.inf
    hi = 1.0
    while hi < 1e6 and stable_k(hi * 2):
        hi *= 2
    upper = hi * 2 if hi >= 1e6 else _bisect(stable_k, lo=hi, hi=hi * 2)
    lo = 1.0
    while lo > 1e-6 and stable_k(lo / 2):
        lo /= 2
    if lo <= 1e-6:
        lower = 0.0
    else:
        a, b = lo / 2, lo
        for _ in range(60):
            mid = math.sqrt(a * b)
            a, b = (a, mid) if stable_k(mid) else (mid, b)
        lower = b
    return upper, lower


def analyse_pid(joint, kp, ki, kv, j_min, j_max, h, delay=DESIGN_DELAY):
    cases = {}
    for label, jj in (('J_min', j_min), ('J_max', j_max)):
        for d in range(delay + 1):
            cases[f'{label} delay {d}'] = spectral_radius(pid_closed_loop(kp, ki, kv, jj, h, d))

    def stable_k(k):
        return all(spectral_radius(pid_closed_loop(k * kp, k * ki, k * kv, jj, h, d)) < 1.0
                   for jj in (j_min, j_max) for d in range(delay + 1))
    upper, lower = _margins(stable_k)
    return JointReport(joint, (kp, ki, kv), cases, upper, lower)


def analyse_pd(joint, kp, kv, h, delays=tuple(range(5))):
    cases = {f'delay {d}': spectral_radius(model_closed_loop(kp, kv, h, d)) for d in delays}

    def stable_k(k):
        return all(spectral_radius(model_closed_loop(k * kp, k * kv, h, d)) < 1.0
                   for d in delays)
    upper, lower = _margins(stable_k)
    return JointReport(joint, (kp, kv), cases, upper, lower)


def analyse_model(joint, kp, kv, h):
    return analyse_pd(joint, kp, kv, h, delays=(0,))


def inertia_ranges(models, poses):
    """Per joint (min, max) of M_jj(q) over models x poses: ((7,), (7,)) kg m^2."""
    diag = np.array([np.diag(m.mass_matrix(q)) for m in models for q in poses])
    return diag.min(axis=0), diag.max(axis=0)


def design_workspace(model_subject, trajectories, payload_kg=5.0, step_s=0.05):
    """Inertia ranges the gains must cover: the poses the trajectories visit, for the model
    subject, the corners of Table 6 (150-200 lb x 50-75 in) and the model subject carrying
    payload_kg at the foot. Returns (j_min (7,), j_max (7,)) kg m^2.
    """
    from exo_rmrctc.core.anthropometry import Subject
    from exo_rmrctc.core.dynamics import LowerLimbModel
    subjects = [model_subject, model_subject.with_payload(payload_kg)]
    subjects += [Subject.from_weight_height(weight_lb=w, height_in=h)
                 for w in (150.0, 200.0) for h in (50.0, 75.0)]
    poses = [np.zeros(7)]
    for traj in trajectories:
        t = np.arange(0.0, traj.duration + 0.5 * step_s, step_s)
        poses.extend(traj.sample(t)[0])
    return inertia_ranges([LowerLimbModel(s) for s in subjects], poses)


def design_all(j_min, j_max, base_period, model_period, delay=DESIGN_DELAY):
    """Designed gains: {'joint_controller': {kp, ki, kv}, 'model_node': {kp, kv},
    'ctc': {kp, kv}} as lists of 7, rounded to 4 significant digits."""
    def r(x):
        return [float(f'{v:.4g}') for v in x]
    pid = [design_pid(j_min[j], j_max[j], base_period, delay=delay) for j in range(7)]
    m_kp, m_kv, _ = design_model(model_period)
    c_kp, c_kv, _ = design_pd(base_period, delay=delay)
    return {'joint_controller': {'kp': r(p[0] for p in pid), 'ki': r(p[1] for p in pid),
                                 'kv': r(p[2] for p in pid)},
            'model_node': {'kp': r([m_kp] * 7), 'kv': r([m_kv] * 7)},
            'ctc': {'kp': r([c_kp] * 7), 'kv': r([c_kv] * 7)}}

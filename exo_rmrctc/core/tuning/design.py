"""Gains designed for the sampled loops (docs/gains.md): robust over the workspace's inertias,
the gain margin and the command delays, as core/tuning/stability.py checks them.

A design places a triple (PID) or double (PD) real pole at -omega and takes the largest
omega for which every case is stable (bisection); the coupled design then lowers the joints
that carry an unstable mode of the coupled loop until none is left.
"""
import math

import numpy as np

from exo_rmrctc.core.discrete import joint_velocity_alpha
from exo_rmrctc.core.tuning.stability import bisect
from exo_rmrctc.core.tuning.stability import coupled_worst
from exo_rmrctc.core.tuning.stability import ctc_closed_loop
from exo_rmrctc.core.tuning.stability import DESIGN_DELAY
from exo_rmrctc.core.tuning.stability import GAIN_MARGIN
from exo_rmrctc.core.tuning.stability import observer_args
from exo_rmrctc.core.tuning.stability import OBSERVER_DELAY
from exo_rmrctc.core.tuning.stability import OBSERVER_MARGIN
from exo_rmrctc.core.tuning.stability import pid_closed_loop
from exo_rmrctc.core.tuning.stability import spectral_radius

__all__ = ['pid_gains', 'design_pid', 'design_coupled', 'design_pd', 'design_model',
           'design_observer', 'SAFETY']

# Designs use this fraction of the largest robust bandwidth, so that rounded gains keep the
# full margin.
SAFETY = 0.9


def _robustly_stable(matrices_for):
    for k in (1.0 / GAIN_MARGIN, 1.0, GAIN_MARGIN):
        for a in matrices_for(k):
            if spectral_radius(a) >= 1.0:
                return False
    return True


def pid_gains(omega, inertia):
    """Triple real pole at -omega for an inertia: (kp, ki, kv)."""
    return 3 * inertia * omega ** 2, inertia * omega ** 3, 3 * inertia * omega


def design_pid(j_min, j_max, h, delay=DESIGN_DELAY, omega_max=math.inf, grid=16,
               velocity_alpha=None):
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
            return lambda k: [pid_closed_loop(k * kp, k * ki, k * kv, jj, h, d, velocity_alpha)
                              for jj in (j_min, j_max) for d in range(delay + 1)]
        try:
            omega = min(bisect(lambda w: _robustly_stable(mats(w))), omega_max)
        except ValueError:
            continue
        if best is None or j_d * omega ** 3 > best[1] * best[0] ** 3:
            best = (omega, j_d)
    if best is None:
        raise ValueError(f'no robustly stable PID for J in [{j_min}, {j_max}] at h = {h}')
    omega, j_d = best[0] * SAFETY, best[1]
    return (*pid_gains(omega, j_d), omega, j_d)


def design_coupled(j_min, j_max, inverse_inertias, h, delay=DESIGN_DELAY, step=0.9,
                   max_iterations=400, nominal=(), velocity_alpha=None):
    """Decentralised PIDs (kp, ki, kv arrays) whose coupled loop is robustly stable.

    Each joint starts from design_pid on [J_min, J_max]. Every joint's loop being stable is
    not enough: M(q) couples the joints, and near-collinear axes (hip rotation, knee rotation
    and ankle pronation with the knee extended) give directions of tiny inertia, so a mode
    that several joints share can go unstable while each joint alone is stable. The design
    therefore checks coupled_closed_loop over every pose in inverse_inertias, gains x
    [1/GAIN_MARGIN, GAIN_MARGIN] and delays 0..delay, and while the worst mode is unstable
    it lowers the joints that carry it (a joint's share: |mode_j|^2 x its gain on the mode,
    Kv for a fast mode, Ki for a slow one; every joint with at least a quarter of the largest
    share): a fast mode by lowering their bandwidth (omega x step), a slow, integral-driven
    mode (below 3 omega of the joints in it) by lowering their integral gain (x step^2).
    Poses that have been worst are kept in an active set, so the full set is swept only to
    confirm. Cases listed in `nominal` are checked at nominal gains only.
    """
    des = [design_pid(j_min[j], j_max[j], h, delay=delay,
                      velocity_alpha=joint_velocity_alpha(velocity_alpha, j))
           for j in range(len(j_min))]
    omega = np.array([x[3] for x in des])
    kp, ki, kv = (np.array([x[i] for x in des]) for i in range(3))
    delays = range(delay + 1)
    active = []
    for step_count in range(1, max_iterations + 1):
        worst = coupled_worst(kp, ki, kv, inverse_inertias, h, delays, poses=active,
                              nominal=nominal, velocity_alpha=velocity_alpha) if active else None
        if worst is None or worst.stable:
            worst = coupled_worst(kp, ki, kv, inverse_inertias, h, delays, first_unstable=True,
                                  nominal=nominal, velocity_alpha=velocity_alpha,
                                  label=f'the coupled design, step {step_count}')
            if worst.stable:
                return kp, ki, kv
            active.append(worst.pose)
        # a joint's share of the mode: its gain on the mode's direction, |mode_j|^2 x gain
        fast = worst.frequency > 3.0 * omega[worst.mode > 0.3].min()
        share = worst.mode ** 2 * (kv if fast else ki)
        part = share >= 0.25 * share.max()
        if fast:
            s = np.where(part, step, 1.0)
            kp, ki, kv, omega = kp * s * s, ki * s ** 3, kv * s, omega * s
        else:
            ki = ki * np.where(part, step * step, 1.0)
    raise ValueError(f'no coupled-stable design in {max_iterations} steps (delay {delay})')


def design_pd(h, delay=DESIGN_DELAY, omega_max=math.inf, velocity_alpha=None):
    """(kp, kv, omega) of a critically damped PD on a unit double integrator (CTC), its
    velocity measured exactly or through the encoder's filter of gain velocity_alpha."""
    def stable(omega):
        return _robustly_stable(lambda k: [ctc_closed_loop(k * omega ** 2, k * 2 * omega, h, d,
                                                           velocity_alpha)
                                           for d in range(delay + 1)])
    omega = min(bisect(stable) * SAFETY, omega_max)
    return omega ** 2, 2 * omega, omega


def design_model(h, omega_max=math.inf):
    """(kp, kv, omega) of loop 1: critically damped, robust to gain x [1/2, 2], no delay."""
    return design_pd(h, delay=0, omega_max=omega_max)


def design_observer(kp, kv, observer_delay, workspace, h, velocity_alpha,
                    delay=OBSERVER_DELAY, margin=OBSERVER_MARGIN, step_hz=5.0, order=1):
    """The observer's bandwidth (Hz) for an inertia-weighted PD (kp, kv) and a Q filter of
    that order: the largest with which the coupled loop is stable over every case of the
    workspace (nominal gains) and delays 0..delay, divided by margin and rounded down to
    step_hz."""
    zero = np.zeros(len(kp))

    def stable_at(hz):
        return coupled_worst(kp, zero, kv, workspace.inverse, h, range(int(delay) + 1),
                             factors=(1.0,), first_unstable=True,
                             velocity_alpha=velocity_alpha,
                             observer=observer_args(hz, h, observer_delay, order),
                             label=f'the observer at {hz:.3g} Hz').stable
    largest = bisect(stable_at, lo=1.0, hi=500.0, iterations=12)
    return max(step_hz, math.floor(largest / margin / step_hz) * step_hz)

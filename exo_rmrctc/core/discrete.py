"""Discrete-time helpers that the laws, the sensors and the loops share: a first-order
low-pass filter's update gain (one, or the velocity estimate's per joint), and the motion
under an acceleration held over a sample."""
import math

from numba.extending import register_jitable
import numpy as np

__all__ = ['estimate_gains', 'extrapolate', 'filter_alpha', 'joint_velocity_alpha',
           'velocity_cutoffs', 'velocity_gain_matrix', 'velocity_gains']


@register_jitable
def extrapolate(q, qd, qdd, dt):
    """(q, qd) of the motion under the held acceleration qdd, dt (s) after (q, qd): how the
    reference and the model's ticks are moved to a later time, by the fast loop, the model
    node and a bag's reader alike. Scalars or broadcasting arrays; compiled inside kernels."""
    return q + qd * dt + 0.5 * qdd * dt ** 2, qd + qdd * dt


def filter_alpha(cutoff_hz, dt):
    """The first-order low-pass update gain a of Encoder (1: no filtering)."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt) if cutoff_hz > 0 else 1.0


def velocity_cutoffs(cutoffs_hz, n):
    """The velocity estimate's low-pass cutoffs (n,) Hz, from one for every joint or one per
    joint: 0 on every joint (the plant's exact velocity) or > 0 on every joint. An estimate
    for some joints and the exact velocity for others is no sensor's, and the sampled-loop
    analysis models the estimate on every joint or on none."""
    f = np.array(np.broadcast_to(np.asarray(cutoffs_hz, dtype=float), (n,)))
    if not np.all(np.isfinite(f)) or f.min() < 0 or (f.max() > 0 and f.min() == 0):
        raise ValueError(f'velocity_filter_hz must be 0 on every joint or > 0 on every joint '
                         f'(velocity_filter_hz: {f.tolist()})')
    return f


def velocity_gains(cutoffs_hz, dt):
    """The update gains (n,) of each joint's velocity low-pass over dt s (filter_alpha), 0
    where the velocity is exact (a 0 cutoff)."""
    f = np.asarray(cutoffs_hz, dtype=float)
    return np.where(f > 0, 1.0 - np.exp(-2.0 * np.pi * f * dt), 0.0)


def estimate_gains(cutoffs_hz, dt):
    """The velocity estimate's update gains per joint as the sampled-loop analysis takes
    them (core/tuning/stability.py): None where the velocity is exact (every cutoff 0)."""
    f = velocity_cutoffs(cutoffs_hz, np.size(cutoffs_hz))
    return velocity_gains(f, dt) if f.max() > 0 else None


def joint_velocity_alpha(velocity_alpha, j):
    """Joint j's velocity filter gain of velocity_alpha (None: exact; one gain for every
    joint, or one per joint), for its own loop."""
    if velocity_alpha is None or np.ndim(velocity_alpha) == 0:
        return velocity_alpha
    return np.asarray(velocity_alpha, dtype=float)[j:j + 1]


def velocity_gain_matrix(velocity_alpha, n):
    """The velocity filter's update gains as an (n, n) diagonal: one for every joint, or one
    per joint."""
    return np.diag(np.broadcast_to(np.asarray(velocity_alpha, dtype=float), (n,)))

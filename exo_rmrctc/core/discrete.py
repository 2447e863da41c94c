"""Discrete-time helpers that the laws, the sensors and the loops share: a first-order
low-pass filter's update gain, and the motion under an acceleration held over a sample."""
import math

from numba.extending import register_jitable

__all__ = ['extrapolate', 'filter_alpha']


@register_jitable
def extrapolate(q, qd, qdd, dt):
    """(q, qd) of the motion under the held acceleration qdd, dt (s) after (q, qd): how the
    reference and the model's ticks are moved to a later time, by the fast loop, the model
    node and a bag's reader alike. Scalars or broadcasting arrays; compiled inside kernels."""
    return q + qd * dt + 0.5 * qdd * dt ** 2, qd + qdd * dt


def filter_alpha(cutoff_hz, dt):
    """The first-order low-pass update gain a of Encoder (1: no filtering)."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt) if cutoff_hz > 0 else 1.0

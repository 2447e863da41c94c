"""What the encoder's quantization does to the torque: the noise gain of a sampled loop, a
design figure beside its stability margins (docs/gains.md).

An absolute encoder of b bits reads each joint to q = 2 pi / 2^b rad. On a leg that moves,
the reading's error is close to white noise, uniform over one step, of variance q^2 / 12, and
the loop hands it on to the torque through the controller's position error, its velocity
estimate (a backward difference: the noise over h, then its low-pass) and the disturbance
observer's derivative of that estimate. In the closed loop of
stability.coupled_closed_loop, the noise enters wherever the controller reads the position
(its error, its integral, its velocity estimate, its observer): every column of the
position's block but the plant's own p+ = p.

Both figures are RMS values per joint (N m) in steady state, at one pose: the torque
command's noise and its step per period. On a moving leg quantization is not perfectly white
(a slow joint's reading steps rarely), so they estimate what a run gives; the offline runs
measure the real thing (analysis/metrics.py's torque figures).
"""
from dataclasses import dataclass
import math

import numpy as np

from exo_rmrctc.core.tuning.stability import coupled_closed_loop

__all__ = ['NoiseGain', 'quantum', 'noise_gain']


def quantum(bits):
    """rad: one step of an absolute encoder of `bits` bits."""
    return 2.0 * math.pi / 2.0 ** int(bits)


@dataclass
class NoiseGain:
    """RMS per joint (n,) N m of the torque command's noise and of its step per period."""

    torque_rms: np.ndarray
    step_rms: np.ndarray


def noise_gain(kp, ki, kv, inverse_inertia, torque_of_command, h, delay, velocity_alpha,
               observer, bits, periods=4000):
    """NoiseGain of the coupled loop (stability.coupled_closed_loop's arguments) for an
    encoder of `bits` bits. torque_of_command : (n, n), the torque per unit command (M_hat
    for an inertia-weighted law, whose command is an acceleration; the identity for a
    torque). periods : how long the impulse responses are followed (the loop must be stable;
    its slowest stable modes decay within that for the shipped designs)."""
    a = coupled_closed_loop(kp, ki, kv, inverse_inertia, h, delay, velocity_alpha, observer)
    n = len(np.atleast_1d(kp))
    if not np.any(ki):
        keep = np.r_[0:2 * n, 3 * n:a.shape[0]]     # a PD's integral: its own mode at z = 1
        a = a[np.ix_(keep, keep)]
    b = a[:, :n].copy()
    b[:n, :n] -= np.eye(n)                          # the plant's own position, noiseless
    c_row = _command_row(a, n, delay)
    d = c_row[:, :n]                                # the command reads this period's noise
    t = np.atleast_2d(np.asarray(torque_of_command, dtype=float))
    sigma2 = quantum(bits) ** 2 / 12.0
    # impulse responses to a unit reading error at each joint: x_1 = B, x_k+1 = A x_k; the
    # command is c_k = C x_k (+ D at k = 0), its torque T c_k
    x = b.copy()
    prev = t @ d                                    # torque at k = 0
    level = prev ** 2
    step = prev ** 2                                # from the zero before the impulse
    for _ in range(periods):
        now = t @ (c_row @ x)
        level += now ** 2
        step += (now - prev) ** 2
        prev = now
        x = a @ x
    return NoiseGain(np.sqrt(sigma2 * level.sum(axis=1)), np.sqrt(sigma2 * step.sum(axis=1)))


def _command_row(a, n, delay):
    """The rows of the command computed from the state: the newest held command's rows with
    a delay, or, without one, what the plant's velocity row adds beyond w+ = w, over h B."""
    if delay:
        # a[state:state + n] holds c_row; with d > 0 the state ends in d blocks of commands
        state = a.shape[0] - delay * n
        return a[state:state + n, :]
    raise ValueError('delay must be >= 1 for the noise gain (delay: 0): the command then '
                     'enters the plant within its period and has no row of its own')

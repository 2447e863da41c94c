"""Joint friction, paper Eqs 41-43 (the Simscape "Rotational Friction" model).

    T = sqrt(2e) (T_brk - T_C) exp(-(w / w_St)^2) (w / w_St) + T_C tanh(w / w_Coul) + f w
    w_St = sqrt(2) w_brk,   w_Coul = w_brk / 10

Odd in w; with f = 0 it peaks at T_brk at w = w_brk. Units: N m, rad/s, N m s/rad.
Table 5's rule: T_C = 0.1 T_peak, T_brk = 0.15 T_peak, f = 0.1, where T_peak is the peak torque
the model needs on the same trajectory (``FrictionModel.from_peak_torque``).
"""
from dataclasses import dataclass
import math

from numba import njit
import numpy as np

__all__ = ['FrictionModel', 'friction_kernel', 'friction_potential_kernel']

_SQRT_2E = math.sqrt(2.0 * math.e)
# min over x of (1 - 2 x^2) exp(-x^2), at x^2 = 3/2: the steepest falling slope of Stribeck.
STRIBECK_MIN_SLOPE_FACTOR = -2.0 * math.exp(-1.5)


@njit(cache=True)
def friction_kernel(w, t_brk, t_c, w_brk, f, torque, slope):
    """Friction torque and its derivative d torque / d w for each element, written in place."""
    for j in range(w.shape[0]):
        w_st = math.sqrt(2.0) * w_brk[j]
        w_coul = 0.1 * w_brk[j]
        x = w[j] / w_st
        e = math.exp(-x * x)
        c = _SQRT_2E * (t_brk[j] - t_c[j])
        th = math.tanh(w[j] / w_coul)
        torque[j] = c * e * x + t_c[j] * th + f[j] * w[j]
        slope[j] = c * e * (1.0 - 2.0 * x * x) / w_st + t_c[j] * (1.0 - th * th) / w_coul + f[j]


@njit(cache=True)
def friction_potential_kernel(w, t_brk, t_c, w_brk, f):
    """Sum over joints of the integral of T(w) dw from 0 to w (N m rad/s), T's potential.

    The plant's implicit step minimises a function that contains it (line search).
    """
    total = 0.0
    for j in range(w.shape[0]):
        w_st = math.sqrt(2.0) * w_brk[j]
        w_coul = 0.1 * w_brk[j]
        x = w[j] / w_st
        c = _SQRT_2E * (t_brk[j] - t_c[j])
        y = abs(w[j] / w_coul)
        log_cosh = y + math.log1p(math.exp(-2.0 * y)) - math.log(2.0)
        total += (0.5 * c * w_st * (1.0 - math.exp(-x * x)) + t_c[j] * w_coul * log_cosh
                  + 0.5 * f[j] * w[j] * w[j])
    return total


@dataclass(frozen=True)
class FrictionModel:
    """Per-joint parameters of Eq 41, each a (n,) array.

    Attributes
    ----------
    breakaway : T_brk, N m (>= coulomb)
    coulomb : T_C, N m (>= 0)
    breakaway_velocity : w_brk, rad/s (> 0)
    viscous : f, N m s/rad (>= 0)
    """

    breakaway: np.ndarray
    coulomb: np.ndarray
    breakaway_velocity: np.ndarray
    viscous: np.ndarray

    def __post_init__(self):
        arrays = {}
        for name in ('breakaway', 'coulomb', 'breakaway_velocity', 'viscous'):
            value = np.atleast_1d(np.asarray(getattr(self, name), dtype=float)).copy()
            if not np.all(np.isfinite(value)):
                raise ValueError(f'friction {name} must be finite ({name}: {value})')
            arrays[name] = value
        n = {v.shape for v in arrays.values()}
        if len(n) != 1 or len(next(iter(n))) != 1:
            raise ValueError(f'friction parameters must be (n,) arrays of one length '
                             f'(shapes: {sorted(n)})')
        if np.any(arrays['coulomb'] < 0):
            raise ValueError(f'friction coulomb must be >= 0 (coulomb: {arrays["coulomb"]})')
        if np.any(arrays['breakaway'] < arrays['coulomb']):
            raise ValueError(f'friction breakaway must be >= coulomb '
                             f'(breakaway: {arrays["breakaway"]}, coulomb: {arrays["coulomb"]})')
        if np.any(arrays['breakaway_velocity'] <= 0):
            raise ValueError(f'friction breakaway_velocity must be > 0 '
                             f'(breakaway_velocity: {arrays["breakaway_velocity"]})')
        if np.any(arrays['viscous'] < 0):
            raise ValueError(f'friction viscous must be >= 0 (viscous: {arrays["viscous"]})')
        for name, value in arrays.items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_peak_torque(cls, peak_torque, breakaway_velocity, viscous=0.1,
                         coulomb_ratio=0.1, breakaway_ratio=0.15):
        """Table 5's rule: T_C = 0.1 T_peak, T_brk = 0.15 T_peak, f = 0.1 N m s/rad."""
        peak = np.abs(np.asarray(peak_torque, dtype=float))
        n = peak.shape
        return cls(breakaway=breakaway_ratio * peak, coulomb=coulomb_ratio * peak,
                   breakaway_velocity=np.broadcast_to(breakaway_velocity, n).astype(float),
                   viscous=np.broadcast_to(viscous, n).astype(float))

    @property
    def size(self):
        return self.breakaway.shape[0]

    def scaled(self, factor):
        """Torques (T_brk, T_C, f) multiplied by factor; velocities unchanged."""
        return FrictionModel(self.breakaway * factor, self.coulomb * factor,
                             self.breakaway_velocity, self.viscous * factor)

    def with_breakaway_velocity(self, breakaway_velocity):
        """The same torques with another w_brk, rad/s (scalar or (n,))."""
        return FrictionModel(self.breakaway, self.coulomb,
                             np.broadcast_to(breakaway_velocity, self.breakaway.shape),
                             self.viscous)

    def torque(self, omega):
        """Friction torque, N m, for omega (..., n) rad/s."""
        return self.torque_and_slope(omega)[0]

    def torque_and_slope(self, omega):
        """(torque N m, d torque / d omega N m s/rad), each shaped like omega (..., n)."""
        w = np.asarray(omega, dtype=float)
        if w.shape[-1:] != (self.size,):
            raise ValueError(f'omega must end in a joint axis of {self.size} '
                             f'(omega.shape: {w.shape})')
        flat = np.ascontiguousarray(w.reshape(-1, self.size))
        torque = np.empty_like(flat)
        slope = np.empty_like(flat)
        for row in range(flat.shape[0]):
            friction_kernel(flat[row], self.breakaway, self.coulomb, self.breakaway_velocity,
                            self.viscous, torque[row], slope[row])
        return torque.reshape(w.shape), slope.reshape(w.shape)

    def max_negative_slope(self):
        """Largest falling slope of T(w) per joint (N m s/rad, >= 0): bounds implicit steps."""
        w_st = math.sqrt(2.0) * self.breakaway_velocity
        stribeck = _SQRT_2E * (self.breakaway - self.coulomb) / w_st
        return np.maximum(0.0, -STRIBECK_MIN_SLOPE_FACTOR * stribeck - self.viscous)

    def as_tuple(self):
        return (self.breakaway, self.coulomb, self.breakaway_velocity, self.viscous)

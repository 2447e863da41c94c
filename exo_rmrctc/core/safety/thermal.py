"""The effort-time (I^2 t) guard of a driver: a first-order thermal model of each motor.

A motor may deliver its peak torque (the effort limit) for a while, its continuous torque for
ever; what burns it is a torque sustained above the continuous one, which the effort limits
alone never stop. Each joint's load is

    d(load)/dt = ((tau / tau_continuous)^2 - load) / time_constant

(the winding's temperature rise over its rated one, with torque proportional to current), so
that a constant continuous torque settles at load 1, and the peak torque reaches 1 after
time_constant * ln(r^2 / (r^2 - 1)) from cold, r = peak / continuous. At load warn_at the
guard warns; at load 1 it derates the joint to its continuous torque, which holds the load at
or under 1, until the load has fallen back under warn_at (the hysteresis keeps it from
chattering at the threshold). The default rating (config/default.yaml) lies well above what
the protocols' motion asks, so that tracking never meets it (bench/bench_thermal.py prints
the largest load each controller reaches).
"""
import math

from numba import njit
import numpy as np

__all__ = ['ThermalGuard', 'NORMAL', 'WARNING', 'DERATED']

NORMAL, WARNING, DERATED = 0, 1, 2


@njit(cache=True)
def _heat(load, state, tau, continuous, decay, warn_at, limit, peak):
    """One step of every joint: the load after tau (N m) acted for the step (decay =
    exp(-dt / time_constant)), each joint's state, and the torque limit for the next step
    (limit, in place: the continuous torque while derated, else the peak). Returns the
    number of joints that entered DERATED."""
    entered = 0
    for j in range(load.shape[0]):
        ratio = tau[j] / continuous[j]
        target = ratio * ratio
        load[j] = target + (load[j] - target) * decay
        if load[j] >= 1.0:
            if state[j] != DERATED:
                entered += 1
            state[j] = DERATED
        elif load[j] >= warn_at:
            if state[j] != DERATED:
                state[j] = WARNING
        else:
            state[j] = NORMAL
        limit[j] = min(peak[j], continuous[j]) if state[j] == DERATED else peak[j]
    return entered


class ThermalGuard:
    """The I^2 t guard of n motors.

    continuous : (n,) N m, the continuous torque of each; peak : (n,) N m, its peak torque
    (the effort limit); time_constant_s : s, the motors' thermal time constant; warn_at : the
    load (fraction of the rating) at which it warns, in (0, 1). limit : the (n,) array of
    torque limits the driver clips with, written in place (the peak, or the continuous torque
    where derated).

    heat(tau, dt) accounts for tau (N m) applied for dt (s), and sets the limits of the next
    step."""

    def __init__(self, continuous, peak, time_constant_s, warn_at, limit):
        self.continuous = np.asarray(continuous, dtype=float).copy()
        self.peak = np.asarray(peak, dtype=float).copy()
        if not (self.continuous > 0).all():
            raise ValueError(f'continuous_torque must be > 0 N m on every joint '
                             f'(continuous_torque: {self.continuous.tolist()})')
        if not time_constant_s > 0:
            raise ValueError(f'thermal_time_constant_s must be > 0 s '
                             f'(thermal_time_constant_s: {time_constant_s})')
        if not 0 < warn_at < 1:
            raise ValueError(f'thermal_warn_at must be in (0, 1) (thermal_warn_at: {warn_at})')
        self.time_constant_s = float(time_constant_s)
        self.warn_at = float(warn_at)
        self.limit = limit
        self.load = np.zeros(len(self.continuous))
        self.state = np.zeros(len(self.continuous), dtype=np.int64)
        self.derates = 0              # times a joint entered the derated state
        self._dt = None
        self._decay = 1.0

    def heat(self, tau, dt):
        if dt != self._dt:            # the same dt nearly always: one exp per change
            self._dt, self._decay = dt, math.exp(-dt / self.time_constant_s)
        self.derates += _heat(self.load, self.state, tau, self.continuous, self._decay,
                              self.warn_at, self.limit, self.peak)

    def warm_up(self):
        """Load the compiled kernel now, not at the first step."""
        n = len(self.load)
        load, state, limit = np.zeros(n), np.zeros(n, dtype=np.int64), self.peak.copy()
        _heat(load, state, np.zeros(n), self.continuous, 1.0, self.warn_at, limit, self.peak)

    def joints(self, state):
        """Indices of the joints in `state` (WARNING or DERATED)."""
        return [int(j) for j in np.flatnonzero(self.state == state)]

    def diagnostics(self, names):
        """Its key/value pairs: the largest load, and the joints warned of and derated."""
        return {'thermal_load_max': float(self.load.max()),
                'thermal_load': ', '.join(f'{x:.3f}' for x in self.load),
                'thermal_warning_joints': ', '.join(names[j] for j in self.joints(WARNING))
                or 'none',
                'thermal_derated_joints': ', '.join(names[j] for j in self.joints(DERATED))
                or 'none',
                'thermal_derates': self.derates}

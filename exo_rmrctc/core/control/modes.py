"""The joint controller's operating modes, and the ramp between them.

- track: the controller follows the reference model (the configured law).
- hold: a damped hold of the pose the leg had when the mode was entered,
  tau = G_hat(q) + Kp (q_hold - q) - Kv qd, with the Eq 54 PID's kp and kv (designed for the
  sampled loop with its delays; without the integral the loop keeps at least their margin)
  and the model's gravity: standing still, or a pause within an exercise.
- gravity_compensation: tau = G_hat(q), the model's gravity only: the wearer moves a
  weightless leg (donning, doffing, guided exercises).
- zero_torque: tau = 0, transparent but for the drives' own friction and inertia, which
  nothing compensates.

A switch blends from the old mode's torque to the new one's over ramp_s (both evaluated at
every state meanwhile: supervisor.Ramp, as after the safe torque). Coming back to track, the
controller's integral starts from zero, as after any period in which it did not drive the
leg. The safe torque (timeouts, the e-stop, faults) overrides every mode.
"""
import numpy as np

from exo_rmrctc.core.safety.supervisor import Ramp

__all__ = ['MODES', 'OperatingMode']

MODES = ('track', 'hold', 'gravity_compensation', 'zero_torque')


class OperatingMode:
    """The current mode of a joint controller, and its torque.

    model : the controller's core.model.dynamics.LowerLimbModel (G_hat); kp, kv : (n,) N m/rad,
    N m s/rad, the hold's gains; effort_limit : (n,) N m; ramp_s : s; reset : called when
    track resumes (the controller's integral)."""

    def __init__(self, model, kp, kv, effort_limit, ramp_s, reset):
        self.model = model
        self.kp = np.asarray(kp, dtype=float)
        self.kv = np.asarray(kv, dtype=float)
        self.effort_limit = np.asarray(effort_limit, dtype=float)
        self.ramp = Ramp(ramp_s)
        self._reset = reset
        self.name = 'track'
        self.previous = None          # the mode blended from while the ramp lasts
        self.hold_q = None
        self.switches = 0

    def request(self, name, t, q):
        """Switch to mode `name` at t (s) with the leg at q (rad); returns (done, why)."""
        if name not in MODES:
            return False, f'mode must be one of {", ".join(MODES)} (mode: {name!r})'
        if name == self.name:
            return True, f'already in {name}'
        if q is None and name == 'hold':
            return False, 'no joint state yet: nothing to hold'
        if name == 'hold':
            self.hold_q = np.array(q, dtype=float)
        if name == 'track':
            self._reset()
        self.previous, self.name = self.name, name
        self.ramp.restart(t)
        self.switches += 1
        return True, f'{self.previous} -> {name} over {self.ramp.ramp_s:g} s'

    def torque(self, t, q, qd, track):
        """The torque (n,) N m at t for the state q, qd; track() gives the tracking law's,
        and is called only when the current or the ramp's previous mode is track."""
        tau = self._law(self.name, q, qd, track)
        if self.ramp.since is None:
            return tau
        blended = self.ramp.blend(t, tau, self._law(self.previous, q, qd, track))
        if self.ramp.since is None:
            self.previous = None
        return blended

    def _law(self, name, q, qd, track):
        if name == 'track':
            return track()
        if name == 'zero_torque':
            return np.zeros(len(q))
        tau = self.model.gravity(q)
        if name == 'hold':
            tau = tau + self.kp * (self.hold_q - q) - self.kv * qd
        return np.clip(tau, -self.effort_limit, self.effort_limit)

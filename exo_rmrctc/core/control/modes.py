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

A switch blends from the torque being applied at that moment (the caller's last command:
the old mode's, a blend in progress, the safe torque's ramp) to the new mode's law,
evaluated live at every state, linearly over ramp_s. So the torque is continuous at every
switch, a switch during a switch included, and the new law's weight grows from the switch
on. (Blending instead by an offset that decays while the new law acts at full weight passed
the new law's own change per period on a moving leg straight through, e.g. the restarted
model's feed-forward after a return to track on a falling leg.) Coming back to track, the
controller's integral starts from zero, as after any period in which it did not drive the
leg. The safe torque (timeouts, the e-stop, faults) overrides every mode.
"""
import numpy as np

__all__ = ['MODES', 'OperatingMode']

MODES = ('track', 'hold', 'gravity_compensation', 'zero_torque')


class OperatingMode:
    """The current mode of a joint controller, and its torque.

    model : the controller's core.model.dynamics.LowerLimbModel (G_hat); kp, kv : (n,) N m/rad,
    N m s/rad, the hold's gains; effort_limit : (n,) N m; ramp_s : s, the blend of a switch;
    reset : called when track resumes (the controller's integral)."""

    def __init__(self, model, kp, kv, effort_limit, ramp_s, reset):
        self.model = model
        self.kp = np.asarray(kp, dtype=float)
        self.kv = np.asarray(kv, dtype=float)
        self.effort_limit = np.asarray(effort_limit, dtype=float)
        self.ramp_s = float(ramp_s)
        self._reset = reset
        self.name = 'track'
        self.hold_q = None
        self.switches = 0
        self._from = None             # (n,) N m: the torque applied at the last switch
        self._since = None            # s: its blend began (None: at the next torque())

    def request(self, name, t, q, applied=None):
        """Switch to mode `name` at t (s) with the leg at q (rad); applied : (n,) N m, the
        torque applied at that moment, to blend from (None: no blend, the caller ramps);
        returns (done, why)."""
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
        previous, self.name = self.name, name
        self._from = None if applied is None or self.ramp_s <= 0 else \
            np.array(applied, dtype=float)
        self._since = None
        self.switches += 1
        return True, f'{previous} -> {name} over {self.ramp_s:g} s'

    def torque(self, t, q, qd, track):
        """The torque (n,) N m at t for the state q, qd; track() gives the tracking law's,
        and is called only in track. After a switch, the blend from the torque applied then
        to the new law begins at the first call."""
        tau = self._law(self.name, q, qd, track)
        if self._from is None:
            return tau
        if self._since is None:
            self._since = t
        alpha = (t - self._since) / self.ramp_s
        if alpha >= 1.0:
            self._from = self._since = None
            return tau
        return alpha * tau + (1.0 - alpha) * self._from

    def _law(self, name, q, qd, track):
        if name == 'track':
            return track()
        if name == 'zero_torque':
            return np.zeros(len(q))
        tau = self.model.gravity(q)
        if name == 'hold':
            tau = tau + self.kp * (self.hold_q - q) - self.kv * qd
        return np.clip(tau, -self.effort_limit, self.effort_limit)

"""Run-time gain changes against the sampled-loop analysis, fast enough for a parameter
callback: the joint controller and the model node refuse a new set of gains that this check
calls unstable (docs/gains.md).

What it covers, at the gains asked for (nominal: no gain margin):
- the running law's own loop, as that law provides it (core/control/law.JointLaw.sampled_loop:
  the coupled PID on M(q), weighted by the model's mass matrix or not; the PD with the
  disturbance observer, its assumed delay and the encoder's velocity filter; CTC's PD on the
  linearised joints), coupled through M(q) where the law's loop is;
- the hold mode's PD (core/control/modes.py, the torque PD of kp and kv on M(q)) when the law's
  gains are kp and kv, which the hold then takes too;
- the model subject with the payload the model is told of (the subject the controller is
  tuned for) at the corners of the range of motion (workspace.range_of_motion_poses(levels=2)),
  where the inertias are extreme; for the inertia-weighted laws its loop sees the identity at
  every pose, one case, and the check is of the sampled loop alone;
- command delays of 0 to D periods: the law's own design delay (its loop's least_delay) and,
  up to stability.REALTIME_DELAY, every further delay at which the gains the node started with
  are stable on these cases, so that a change never tolerates less delay than the start;
- loop 1 (the reference model at the model rate) exactly, per joint (model_refusal).

What it does not cover, and `exo-rmrctc gains --check` does: the gain margin (x 1/2 .. 2),
Table 6's subjects and the payloads the model is not told of (so, for the weighted laws, the
mismatch between the model and the leg), the range of motion between its corners and the
protocol's poses, and the configuration's own plant delay beyond D. Gains it accepts have
passed no more than this; a change meant to stay is checked in full before it goes into a
parameter file.
"""
import numpy as np

from exo_rmrctc.core.discrete import estimate_gains
from exo_rmrctc.core.discrete import joint_velocity_alpha
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.tuning import stability
from exo_rmrctc.core.tuning.sampled import ComputedTorqueLoop
from exo_rmrctc.core.tuning.sampled import ObserverLoop
from exo_rmrctc.core.tuning.workspace import range_of_motion_poses

__all__ = ['RuntimeCheck', 'model_refusal']


def _case_key(m):
    """Cases whose loop matrices agree to 1e-9 are one case (the weighted loops see the
    identity on the tuned subject at every pose)."""
    return (np.round(m, 9) + 0.0).tobytes()      # + 0.0: -0.0 and 0.0 are one


def _values(changed):
    """'name: [v, ...], ...' of {name: 7 values}."""
    return ', '.join(f'{name}: [' + ', '.join(f'{float(v):g}' for v in value) + ']'
                     for name, value in changed.items())


class RuntimeCheck:
    """The fast stability check of a running law's gains, set up once at start; refusal(p,
    changed) then answers for each proposed set of joint_controller parameters p.

    sampled_loop : p -> the law's loop (core/control/laws.Law.sampled_loop)
    gains : the law's gain parameters (Law.gains: kp, ki, kv names, None for a gain it has
        not); when they are kp and kv the hold mode's PD is checked too (it takes them)
    start : the joint_controller parameters the node started with (shared ones included)
    person : the model's core.model.anthropometry.Subject, without its payload
    """

    def __init__(self, sampled_loop, gains, start, person):
        self.sampled_loop = sampled_loop
        self.h = float(start['base_period_s'])
        self.alpha = estimate_gains(start['velocity_filter_hz'], self.h)
        self.names = tuple(name for name in gains if name)
        self.hold = gains[0] == 'kp' and gains[2] == 'kv'
        self.least_delay = sampled_loop(start).least_delay
        model = LowerLimbModel(person.with_payload(start['model_payload_kg']))
        poses = range_of_motion_poses(levels=2)
        own = [model.mass_matrix(q) for q in poses]
        plain = [np.linalg.inv(m) for m in own]
        # the model's acceleration command through its own mass matrix: M^-1 M, the identity
        self.cases = {'none': self._distinct(plain, poses),
                      'model': self._distinct([m @ o for m, o in zip(plain, own)], poses)}
        self.delay = self.least_delay
        while self.delay < max(stability.REALTIME_DELAY, self.least_delay) \
                and self._worst(start, [self.delay + 1])[0] < 1.0:
            self.delay += 1

    def _distinct(self, inverses, poses):
        """[(inverse, pose (7,) rad, diagonal)] without repeated cases; diagonal: the
        off-diagonal terms are below the rounding of _case_key, and the case is stored
        diagonal."""
        seen, out = set(), []
        for i, m in enumerate(inverses):
            key = _case_key(m)
            if key not in seen:
                seen.add(key)
                diagonal = np.all(np.abs(m - np.diag(np.diag(m))) < 1e-9)
                out.append((np.diag(np.diag(m)) if diagonal else m, poses[i], diagonal))
        return out

    def _loops(self, p):
        """[(what, kp, ki, kv, observer or None, cases)] of the loops p runs (cases None:
        CTC's PD on each linearised joint)."""
        loop = self.sampled_loop(p)
        if isinstance(loop, ComputedTorqueLoop):
            return [('loop', loop.kp, None, loop.kv, None, None)]
        observer = None
        if isinstance(loop, ObserverLoop):
            observer = (loop.observer_hz, loop.observer_delay, getattr(loop, 'order', 1))
        out = [('loop', loop.kp, loop.ki, loop.kv, observer, self.cases[loop.weighting])]
        if self.hold:
            out.append(('hold', np.asarray(p['kp'], dtype=float), np.zeros(len(loop.kp)),
                        np.asarray(p['kv'], dtype=float), None, self.cases['none']))
        return out

    def _pieces(self, kp, ki, kv, observer, m_inv, diagonal):
        """coupled_worst's (kp, ki, kv, inverse inertia, observer, velocity filter gains)
        for one case: a diagonal case is one loop per joint, as the coupled matrix is then
        those loops permuted, and a 7-joint loop with equal poles costs the eigenvalue solver
        far more."""
        def obs(n):
            if observer is None:
                return None
            hz, delay, order = observer
            alpha = stability.observer_args(hz, self.h, delay)[0]
            # a first-order Q filter is observer_args' tuple without an order
            return (alpha, np.eye(n), delay) + ((order,) if order != 1 else ())
        alpha = self.alpha
        if not diagonal:
            return [(kp, ki, kv, m_inv, obs(len(kp)), alpha)]
        return [(kp[j:j + 1], ki[j:j + 1], kv[j:j + 1], m_inv[j:j + 1, j:j + 1], obs(1),
                 joint_velocity_alpha(alpha, j))
                for j in range(len(kp))]

    def _worst(self, p, delays):
        """(|z|, where) of the worst case of the loops p runs over delays; stops at the
        first unstable case."""
        worst = (0.0, '')
        for what, kp, ki, kv, observer, cases in self._loops(p):
            if cases is None:
                for j in range(len(kp)):
                    for d in delays:
                        r = stability.spectral_radius(
                            stability.model_closed_loop(kp[j], kv[j], self.h, d))
                        if r > worst[0]:
                            worst = (r, f'joint {j}, delay {d}')
                        if r >= 1.0:
                            return worst
                continue
            for m_inv, q, diagonal in cases:
                for piece in self._pieces(kp, ki, kv, observer, m_inv, diagonal):
                    c = stability.coupled_worst(*piece[:3], [piece[3]], self.h, delays,
                                                factors=(1.0,), first_unstable=True,
                                                velocity_alpha=piece[5], observer=piece[4])
                    if c.radius > worst[0]:
                        pose = ' '.join(f'{v:.0f}' for v in np.degrees(q))
                        worst = (c.radius, f'{what}, pose {pose} deg, delay {c.delay}')
                    if c.radius >= 1.0:
                        return worst
        return worst

    def worst(self, p):
        """(|z|, where) of the worst closed-loop pole over the check's cases and delays
        0..self.delay with the parameters p (stable: |z| < 1)."""
        return self._worst(p, range(self.delay + 1))

    def refusal(self, p, changed):
        """The reason to refuse parameters p, whose `changed` ({name: value}) are new, or None
        when every case is stable."""
        if not any(name in changed for name in self.names + (('kp', 'kv') if self.hold
                                                             else ())):
            return None
        radius, where = self.worst(p)
        if radius < 1.0:
            return None
        return (f'{" and ".join(changed)} must keep the sampled loop stable: |z| {radius:.4f} '
                f'at {where} (`exo-rmrctc gains --check` has the full check) '
                f'({_values(changed)})')


def model_refusal(kp, kv, h_model, changed):
    """The reason to refuse loop 1's gains kp, kv (7,) at the model period h_model (s), of
    which `changed` ({name: value}) are new, or None: the reference model's error dynamics
    per joint (stability.model_closed_loop, no delay: loop 1 is exact)."""
    for j, (p, v) in enumerate(zip(kp, kv)):
        r = stability.spectral_radius(stability.model_closed_loop(p, v, h_model))
        if r >= 1.0:
            return (f'{" and ".join(changed)} must keep the reference model stable: |z| '
                    f'{r:.4f} at joint {j} ({_values(changed)})')
    return None

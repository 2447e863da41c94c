"""The "physical" leg: full M, V, G plus Eq 41 friction, torque held over each period.

Integration (docs/results.md, "Plant integrator"): per period h the smooth terms M(q) and
V + G are evaluated once at the start (they change little in 1 ms), the friction is implicit:
each of n substeps of length h_s solves

    M (v+ - v) = h_s (tau - V - G - F(v+)),    q+ = q + h_s (v + v+) / 2

by Newton's method on the convex function whose gradient is that residual
(0.5 (v+ - v)' M (v+ - v) / h_s - (tau - V - G)' v+ + sum P_j(v+_j), P' = F), with a
backtracking line search. The function is convex when M / h_s - diag(s_j) is positive
definite, s_j being joint j's steepest falling friction slope (Stribeck); n doubles until it
is, so the step is well posed even at omega_brk = 0.01 rad/s, where F rises at about
1.08 T_peak / omega_brk = 108 T_peak per rad/s near zero velocity (a few thousand N m s/rad
on a leg of 0.1-1 kg m^2: time constants of microseconds), a stiffness no explicit 1 kHz
scheme survives.
"""

import math

from numba import njit
import numpy as np

from exo_rmrctc.core.model import rigid_body
from exo_rmrctc.core.model.friction import friction_kernel
from exo_rmrctc.core.model.friction import friction_potential_kernel
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.kinematics import STOP_MARGIN_DEG
from exo_rmrctc.core.records import define

__all__ = ['Plant', 'PlantArgs', 'plant_step_kernel', 'end_stop_kernel',
           'reference_step_kernel']

PlantArgs = define(globals(), 'PlantArgs', (
    'params', 't_brk', 't_c', 'w_brk', 'f', 'neg_slope', 'q', 'v', 'limit', 'n_min', 'applied',
    'friction_out', 'end_stops', 'lower', 'upper', 'stiffness', 'damping', 'stop_torque',
    'stop_viscous'),
    'What the kernels take of a Plant: its model, friction, limits and end stops, and its '
    'state and output arrays, which they update.')


@njit(cache=True)
def _new_plant_args(*fields):
    """A PlantArgs, built in compiled code: numba's cache keeps this constructor, where the
    record's own would compile again in every process."""
    return PlantArgs(*fields)

_MAX_SUBSTEPS = 1024
RESIDUAL_TOL = 1e-9   # N m
STOP_PENETRATION = 0.05   # rad pressed into a stop by the actuator at full torque


@njit(cache=True)
def _outside(q, lower, upper):
    """Whether any joint is beyond its end stop, compiled: it runs at every step, where
    numpy's two any() calls would cost more than the loop (bench/bench_plants.py prints the
    step's cost)."""
    for i in range(q.shape[0]):
        if q[i] < lower[i] or q[i] > upper[i]:
            return True
    return False


@njit(cache=True)
def end_stop_kernel(p, h):
    """The end stops of the plant p (its PlantArgs) over the coming period h, linear in the end
    velocity v+: -k (q + h (v + v+) / 2 - stop) - c v+ (c while moving in), split into the
    held part (p.stop_torque) and the implicit rate on v+ (p.stop_viscous); both zero inside
    the stops. Returns whether any joint is beyond its stop."""
    q, v, lower, upper, stiffness, damping = p.q, p.v, p.lower, p.upper, p.stiffness, p.damping
    stop_torque, stop_viscous = p.stop_torque, p.stop_viscous
    for i in range(q.shape[0]):
        below = min(q[i] - lower[i], 0.0)
        above = max(q[i] - upper[i], 0.0)
        k = stiffness[i] if (below < 0.0 or above > 0.0) else 0.0
        into = (below < 0.0 and v[i] < 0.0) or (above > 0.0 and v[i] > 0.0)
        stop_torque[i] = -k * (below + above + 0.5 * h * v[i])
        stop_viscous[i] = 0.5 * h * k + (damping[i] if into else 0.0)
    return _outside(q, lower, upper)


@njit(cache=True)
def _objective(m, v0, v1, rhs, hs, t_brk, t_c, w_brk, f, viscous):
    n = v0.shape[0]
    quad = 0.0
    lin = 0.0
    for i in range(n):
        di = v1[i] - v0[i]
        for j in range(n):
            quad += di * m[i, j] * (v1[j] - v0[j])
        lin += rhs[i] * v1[i] - 0.5 * viscous[i] * v1[i] * v1[i]
    return 0.5 * quad / hs - lin + friction_potential_kernel(v1, t_brk, t_c, w_brk, f)


@njit(cache=True)
def plant_step_kernel(p, command, h):
    """Advance the plant p's (q, v) (its PlantArgs) in place over h with the command,
    saturated at +-limit, plus the end stops' torque (p.stop_torque, not saturated), both
    held, and a per-joint viscous torque -p.stop_viscous v+ taken implicitly (the end stops'
    damping and spring rate, which would be unstable explicitly along the leg's directions of
    tiny inertia).

    p.applied: the saturated torque (N m); p.friction_out: mean friction torque over the
    period (N m), i.e. its impulse / h. Returns the number of substeps used.
    """
    params, t_brk, t_c, w_brk, f, neg_slope = p.params, p.t_brk, p.t_c, p.w_brk, p.f, \
        p.neg_slope
    q, v, limit, n_min, applied, friction_out = p.q, p.v, p.limit, p.n_min, p.applied, \
        p.friction_out
    external, viscous = p.stop_torque, p.stop_viscous
    n = q.shape[0]
    for i in range(n):
        applied[i] = min(max(command[i], -limit[i]), limit[i])
    tau = applied
    m = np.empty((n, n))
    bias = np.empty(n)
    rigid_body.mass_matrix_and_bias(params, q, v, 1.0, m, bias)
    n_sub = n_min
    test = np.empty((n, n))
    low = np.zeros((n, n))
    while n_sub < _MAX_SUBSTEPS:
        hs = h / n_sub
        for i in range(n):
            for j in range(n):
                test[i, j] = m[i, j] / hs
            test[i, i] -= neg_slope[i]
        if rigid_body.cholesky_factor(test, low):
            break
        n_sub *= 2
    hs = h / n_sub
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = tau[i] + external[i] - bias[i]
    fr = np.empty(n)
    slope = np.empty(n)
    jac = np.empty((n, n))
    resid = np.empty(n)
    dv = np.empty(n)
    trial = np.empty(n)
    v0 = np.empty(n)
    for i in range(n):
        friction_out[i] = 0.0
    # Converged when the torque balance holds to RESIDUAL_TOL N m (an impulse of
    # RESIDUAL_TOL * hs): far below any torque that matters, far above rounding.
    tol = RESIDUAL_TOL * hs
    for _ in range(n_sub):
        v0[:] = v
        for _it in range(50):
            friction_kernel(v, t_brk, t_c, w_brk, f, fr, slope)
            worst = 0.0
            for i in range(n):
                s = 0.0
                for j in range(n):
                    s += m[i, j] * (v[j] - v0[j])
                    jac[i, j] = m[i, j]
                resid[i] = -(s - hs * (rhs[i] - fr[i] - viscous[i] * v[i]))
                worst = max(worst, abs(resid[i]))
                # Falling (Stribeck) slopes are left out of the Newton matrix: it stays
                # positive definite, so the step is a descent direction of the objective.
                jac[i, i] += hs * (max(slope[i], 0.0) + viscous[i])
            if worst <= tol:
                break
            rigid_body.cholesky_solve(jac, resid, dv)
            base = _objective(m, v0, v, rhs, hs, t_brk, t_c, w_brk, f, viscous)
            slope_dir = 0.0
            for i in range(n):
                slope_dir -= resid[i] * dv[i] / hs
            alpha = 1.0
            for _ls in range(30):
                for i in range(n):
                    trial[i] = v[i] + alpha * dv[i]
                # Armijo, allowing for rounding: near the solution the decrease Newton
                # promises is below the objective's own rounding error.
                if _objective(m, v0, trial, rhs, hs, t_brk, t_c, w_brk, f, viscous) <= \
                        base + 1e-4 * alpha * slope_dir + 1e-13 * (1.0 + abs(base)):
                    break
                alpha *= 0.5
            v[:] = trial
        friction_kernel(v, t_brk, t_c, w_brk, f, fr, slope)
        for i in range(n):
            # trapezoidal position update: exact for a held acceleration, so the plant's
            # response to a held torque is the zero-order-hold response the gain design
            # assumes (q += h v+ would double the h^2 term and destabilise stiff loops)
            q[i] += 0.5 * hs * (v0[i] + v[i])
            friction_out[i] += fr[i] / n_sub
    return n_sub


@njit(cache=True)
def _derivative(params, t_brk, t_c, w_brk, f, q, v, tau, acc):
    n = q.shape[0]
    fr = np.empty(n)
    slope = np.empty(n)
    friction_kernel(v, t_brk, t_c, w_brk, f, fr, slope)
    net = np.empty(n)
    for i in range(n):
        net[i] = tau[i] - fr[i]
    rigid_body.forward_dynamics(params, q, v, net, acc)


@njit(cache=True)
def reference_step_kernel(params, t_brk, t_c, w_brk, f, q, v, tau, h, n_steps):
    """Classical RK4 with n_steps fine steps over h, all terms re-evaluated at every stage.

    The accuracy reference for the plant integrator (tests, docs); explicit, so it needs
    steps well below the friction's time constant M / (dF/dw).
    """
    n = q.shape[0]
    hs = h / n_steps
    k1q, k2q, k3q, k4q = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    k1v, k2v, k3v, k4v = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    qt, vt = np.empty(n), np.empty(n)
    for _ in range(n_steps):
        k1q[:] = v
        _derivative(params, t_brk, t_c, w_brk, f, q, v, tau, k1v)
        for i in range(n):
            qt[i] = q[i] + 0.5 * hs * k1q[i]
            vt[i] = v[i] + 0.5 * hs * k1v[i]
        k2q[:] = vt
        _derivative(params, t_brk, t_c, w_brk, f, qt, vt, tau, k2v)
        for i in range(n):
            qt[i] = q[i] + 0.5 * hs * k2q[i]
            vt[i] = v[i] + 0.5 * hs * k2v[i]
        k3q[:] = vt
        _derivative(params, t_brk, t_c, w_brk, f, qt, vt, tau, k3v)
        for i in range(n):
            qt[i] = q[i] + hs * k3q[i]
            vt[i] = v[i] + hs * k3v[i]
        k4q[:] = vt
        _derivative(params, t_brk, t_c, w_brk, f, qt, vt, tau, k4v)
        for i in range(n):
            q[i] += hs / 6.0 * (k1q[i] + 2 * k2q[i] + 2 * k3q[i] + k4q[i])
            v[i] += hs / 6.0 * (k1v[i] + 2 * k2v[i] + 2 * k3v[i] + k4v[i])


class Plant:
    """The simulated leg. State q, qd (rad, rad/s); ``step(tau)`` advances one period dt.

    model : LowerLimbModel of the *plant's* subject (may differ from the controller's)
    friction : FrictionModel of the plant's joints
    dt : s; effort_limit : (7,) N m actuator saturation; substeps_min : fewest substeps
    reference_steps : if > 0, integrate instead with ``reference_step_kernel`` (RK4, that many
        steps per period): the slow accuracy reference used to validate the implicit plant
    end_stops : model the joints' end stops (default): STOP_MARGIN beyond each range of
        motion, a spring of effort_limit / STOP_PENETRATION (the actuator at full torque
        presses 3 deg into the stop) with critical damping while moving into it. An unstable
        or wrong command then gives bounded, physical motion.
    """

    name = 'builtin'

    def __init__(self, model, friction, dt, effort_limit, substeps_min=1, reference_steps=0,
                 end_stops=True):
        self.reference_steps = int(reference_steps)
        self.model = model
        self.friction = friction
        self.dt = float(dt)
        self.effort_limit = np.ascontiguousarray(
            np.broadcast_to(np.asarray(effort_limit, dtype=float), (N_JOINTS,))).copy()
        if not np.all(self.effort_limit >= 0):
            raise ValueError(f'effort_limit must be >= 0 (effort_limit: {effort_limit})')
        self.substeps_min = int(substeps_min)
        self._fric = friction.as_tuple()
        self._neg_slope = np.ascontiguousarray(friction.max_negative_slope())
        self.applied = np.zeros(N_JOINTS)
        self.friction_torque = np.zeros(N_JOINTS)
        self.stop_torque = np.zeros(N_JOINTS)
        self._stop_viscous = np.zeros(N_JOINTS)
        self._stops_active = False
        self.substeps = 0
        lower, upper = position_limits()
        margin = math.radians(STOP_MARGIN_DEG)
        self.stop_lower, self.stop_upper = lower - margin, upper + margin
        self.stop_stiffness = np.maximum(self.effort_limit, 10.0) / STOP_PENETRATION
        inertia = np.diag(model.mass_matrix(np.zeros(N_JOINTS)))
        self.stop_damping = 2.0 * np.sqrt(self.stop_stiffness * inertia)
        self.end_stops = bool(end_stops)
        self.q, self.qd = np.zeros(N_JOINTS), np.zeros(N_JOINTS)
        self.args = self._args(self.q, self.qd, self.stop_torque, self._stop_viscous)

    @classmethod
    def build(cls, model, friction, dt, p):
        """The plant seam's constructor (engines.py): p, the plant_simulator section."""
        return cls(model, friction, dt, p['effort_limit'], p['substeps_min'],
                   end_stops=p['end_stops'])

    def statistics(self):
        return {'plant_engine': self.name, 'plant_substeps': self.substeps}

    def _args(self, q, v, stop_torque, stop_viscous):
        t_brk, t_c, w_brk, f = self._fric
        return _new_plant_args(self.model.params, t_brk, t_c, w_brk, f, self._neg_slope, q,
                               v, self.effort_limit, self.substeps_min, self.applied,
                               self.friction_torque, self.end_stops, self.stop_lower,
                               self.stop_upper, self.stop_stiffness, self.stop_damping,
                               stop_torque, stop_viscous)

    def reset(self, q0, qd0=None):
        """Start from a pose (rad) and velocity (rad/s), in place: the kernels hold the
        arrays."""
        self.q[:] = q0
        self.qd[:] = 0.0 if qd0 is None else qd0

    def warm_up(self):
        """One step from the current state, then the state restored: loads the compiled
        kernels now (loading one from numba's cache takes longer than a period) instead of
        inside a real period. The end stops' kernel runs only at a first contact, which a
        real-time loop must not stall on, so it is loaded here too, on scratch arrays."""
        state = (self.q.copy(), self.qd.copy(), self.applied.copy(),
                 self.friction_torque.copy())
        self.step(np.zeros(N_JOINTS))
        end_stop_kernel(self._args(self.stop_upper + 1.0, np.ones(N_JOINTS),
                                   np.zeros(N_JOINTS), np.zeros(N_JOINTS)), self.dt)
        self.q[:], self.qd[:] = state[0], state[1]
        self.applied[:], self.friction_torque[:] = state[2], state[3]

    def step(self, tau, h=None):
        """Apply tau (7,) N m, saturated at the actuator limits, over h s (default: dt)."""
        h = self.dt if h is None else float(h)
        # (the stops' kernel only while a joint is or was just beyond its stop: each compiled
        # call's dispatch costs more than the check)
        if self.end_stops and (self._stops_active
                               or _outside(self.q, self.stop_lower, self.stop_upper)):
            self._stops_active = end_stop_kernel(self.args, h)
        t_brk, t_c, w_brk, f = self._fric
        if self.reference_steps:
            np.clip(tau, -self.effort_limit, self.effort_limit, out=self.applied)
            qd0 = self.qd.copy()
            # (the stops' implicit rate acts on the period-start velocity here: the RK4
            # reference is for validation inside the range of motion)
            reference_step_kernel(self.model.params, t_brk, t_c, w_brk, f, self.q, self.qd,
                                  self.applied + self.stop_torque - self._stop_viscous * self.qd,
                                  h, self.reference_steps)
            # friction over the period from the RK4 trajectory's momentum balance is not
            # tracked; report the friction at the period's mean velocity instead
            self.friction_torque[:] = self.friction.torque(0.5 * (qd0 + self.qd))
            self.substeps = self.reference_steps
            return self.friction_torque
        self.substeps = plant_step_kernel(self.args, np.asarray(tau, dtype=float), h)
        return self.friction_torque

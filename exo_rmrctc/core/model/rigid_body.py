"""Compiled rigid-body kernels for a 7-link modified-DH serial chain (numba, no allocation
in the recursions).

``params`` is the tuple ``(alpha, a, d, theta_offset, mass, com, inertia, gravity)`` built by
``LowerLimbModel``: shapes (7,), (7,), (7,), (7,), (7,), (7, 3), (7, 3, 3), (3,), SI units,
centres of mass and inertias (about the CoM) in each link's own frame, gravity as the
acceleration vector in the base frame.

The recursive Newton-Euler algorithm follows Craig, Introduction to Robotics, Eqs 6.45-6.53
(outward velocity/acceleration pass, inward force pass). Gravity enters as a base acceleration
of -g.  Why compiled: docs/dependencies.md (numba) gives the measured per-call cost.
"""
import math

from numba import njit
import numpy as np

N = 7


@njit(cache=True, inline='always')
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline='always')
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline='always')
def _mv(m, v):
    return (m[0, 0] * v[0] + m[0, 1] * v[1] + m[0, 2] * v[2],
            m[1, 0] * v[0] + m[1, 1] * v[1] + m[1, 2] * v[2],
            m[2, 0] * v[0] + m[2, 1] * v[1] + m[2, 2] * v[2])


@njit(cache=True, inline='always')
def _mtv(m, v):
    return (m[0, 0] * v[0] + m[1, 0] * v[1] + m[2, 0] * v[2],
            m[0, 1] * v[0] + m[1, 1] * v[1] + m[2, 1] * v[2],
            m[0, 2] * v[0] + m[1, 2] * v[1] + m[2, 2] * v[2])


@njit(cache=True)
def link_rotations(params, q, rot, pos):
    """Rotation (7, 3, 3) and origin (7, 3) of each frame i in frame i-1, written in place."""
    alpha, a, d, offset = params[0], params[1], params[2], params[3]
    for i in range(N):
        ca, sa = math.cos(alpha[i]), math.sin(alpha[i])
        th = q[i] + offset[i]
        ct, st = math.cos(th), math.sin(th)
        rot[i, 0, 0] = ct
        rot[i, 0, 1] = -st
        rot[i, 0, 2] = 0.0
        rot[i, 1, 0] = st * ca
        rot[i, 1, 1] = ct * ca
        rot[i, 1, 2] = -sa
        rot[i, 2, 0] = st * sa
        rot[i, 2, 1] = ct * sa
        rot[i, 2, 2] = ca
        pos[i, 0] = a[i]
        pos[i, 1] = -sa * d[i]
        pos[i, 2] = ca * d[i]


@njit(cache=True)
def _rnea(params, rot, pos, qd, qdd, gravity_scale, tau):
    mass, com, inertia, gravity = params[4], params[5], params[6], params[7]
    force = np.empty((N, 3))
    moment = np.empty((N, 3))
    w = (0.0, 0.0, 0.0)
    wd = (0.0, 0.0, 0.0)
    vd = (-gravity_scale * gravity[0], -gravity_scale * gravity[1],
          -gravity_scale * gravity[2])
    for i in range(N):
        r = rot[i]
        p = (pos[i, 0], pos[i, 1], pos[i, 2])
        rw = _mtv(r, w)
        w_new = (rw[0], rw[1], rw[2] + qd[i])
        rwd = _mtv(r, wd)
        wd_new = (rwd[0] + rw[1] * qd[i], rwd[1] - rw[0] * qd[i], rwd[2] + qdd[i])
        vd_new = _mtv(r, _add(_add(_cross(wd, p), _cross(w, _cross(w, p))), vd))
        c = (com[i, 0], com[i, 1], com[i, 2])
        vcd = _add(_add(_cross(wd_new, c), _cross(w_new, _cross(w_new, c))), vd_new)
        inertia_i = inertia[i]
        iw = _mv(inertia_i, w_new)
        n_i = _add(_mv(inertia_i, wd_new), _cross(w_new, iw))
        for k in range(3):
            force[i, k] = mass[i] * vcd[k]
            moment[i, k] = n_i[k]
        w, wd, vd = w_new, wd_new, vd_new
    f = (0.0, 0.0, 0.0)
    n = (0.0, 0.0, 0.0)
    for i in range(N - 1, -1, -1):
        fi = (force[i, 0], force[i, 1], force[i, 2])
        c = (com[i, 0], com[i, 1], com[i, 2])
        ni = _add((moment[i, 0], moment[i, 1], moment[i, 2]), _cross(c, fi))
        if i < N - 1:
            r = rot[i + 1]
            rf = _mv(r, f)
            ni = _add(_add(ni, _mv(r, n)),
                      _cross((pos[i + 1, 0], pos[i + 1, 1], pos[i + 1, 2]), rf))
            fi = _add(fi, rf)
        tau[i] = ni[2]
        f, n = fi, ni


@njit(cache=True)
def _mass_matrix(params, rot, pos, out):
    zero = np.zeros(N)
    unit = np.zeros(N)
    col = np.empty(N)
    for j in range(N):
        unit[j] = 1.0
        _rnea(params, rot, pos, zero, unit, 0.0, col)
        unit[j] = 0.0
        for i in range(N):
            out[i, j] = col[i]
    for i in range(N):
        for j in range(i + 1, N):
            s = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = s
            out[j, i] = s


@njit(cache=True)
def inverse_dynamics(params, q, qd, qdd, gravity_scale, tau):
    """tau = M qdd + V(q, qd) + gravity_scale * G(q), written into tau (7,)."""
    rot = np.empty((N, 3, 3))
    pos = np.empty((N, 3))
    link_rotations(params, q, rot, pos)
    _rnea(params, rot, pos, qd, qdd, gravity_scale, tau)


@njit(cache=True)
def mass_matrix(params, q, out):
    """M(q), (7, 7), written into out."""
    rot = np.empty((N, 3, 3))
    pos = np.empty((N, 3))
    link_rotations(params, q, rot, pos)
    _mass_matrix(params, rot, pos, out)


@njit(cache=True)
def mass_matrix_and_bias(params, q, qd, gravity_scale, m_out, bias_out):
    """M(q) and V(q, qd) + gravity_scale * G(q), sharing one set of link transforms."""
    rot = np.empty((N, 3, 3))
    pos = np.empty((N, 3))
    link_rotations(params, q, rot, pos)
    _mass_matrix(params, rot, pos, m_out)
    _rnea(params, rot, pos, qd, np.zeros(N), gravity_scale, bias_out)


@njit(cache=True)
def cholesky_factor(a, low):
    """Lower Cholesky factor of symmetric a (n, n) into low; False if a is not SPD."""
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= low[j, k] * low[j, k]
        if not s > 0.0:
            return False
        ljj = math.sqrt(s)
        low[j, j] = ljj
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / ljj
    return True


@njit(cache=True)
def cholesky_solve(a, b, out):
    """Solve a x = b for symmetric positive definite a (n, n); returns False if not SPD."""
    n = a.shape[0]
    low = np.zeros((n, n))
    if not cholesky_factor(a, low):
        return False
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= low[i, k] * out[k]
        out[i] = s / low[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= low[k, i] * out[k]
        out[i] = s / low[i, i]
    return True


@njit(cache=True)
def forward_dynamics(params, q, qd, tau, qdd):
    """qdd = M(q)^-1 (tau - V(q, qd) - G(q)), written into qdd; False if M is not SPD."""
    m = np.empty((N, N))
    bias = np.empty(N)
    mass_matrix_and_bias(params, q, qd, 1.0, m, bias)
    rhs = np.empty(N)
    for i in range(N):
        rhs[i] = tau[i] - bias[i]
    return cholesky_solve(m, rhs, qdd)


@njit(cache=True)
def com_positions(params, q, out):
    """Centre of mass of each link in the base frame, (7, 3), written into out."""
    com = params[5]
    rot = np.empty((N, 3, 3))
    pos = np.empty((N, 3))
    link_rotations(params, q, rot, pos)
    r_acc = np.eye(3)
    r_new = np.empty((3, 3))
    p_acc = (0.0, 0.0, 0.0)
    for i in range(N):
        p_acc = _add(p_acc, _mv(r_acc, (pos[i, 0], pos[i, 1], pos[i, 2])))
        for r in range(3):   # r_acc = r_acc @ rot[i], by hand: numba's matmul needs BLAS
            for c in range(3):
                r_new[r, c] = (r_acc[r, 0] * rot[i, 0, c] + r_acc[r, 1] * rot[i, 1, c]
                               + r_acc[r, 2] * rot[i, 2, c])
        r_acc[:, :] = r_new
        c_world = _add(p_acc, _mv(r_acc, (com[i, 0], com[i, 1], com[i, 2])))
        for k in range(3):
            out[i, k] = c_world[k]

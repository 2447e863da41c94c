"""An independent formulation of the leg's dynamics, for tests only.

Lagrange (paper Eqs 31-35) from the numpy forward kinematics: M from link Jacobians,
G as the gradient of the potential energy, V from the Christoffel symbols of M, both by central
finite differences. Shares only the segment data with the Newton-Euler core.
"""
import numpy as np

from exo_rmrctc.core.model.kinematics import forward_kinematics

EPS = 1e-6


def mass_matrix(model, q):
    frames = forward_kinematics(model.dh, q)
    m = np.zeros((7, 7))
    for link in range(7):
        if model.mass[link] == 0.0:
            continue
        pose = frames[link + 1]
        rot = pose[:3, :3]
        com = pose[:3, :3] @ model.com[link] + pose[:3, 3]
        jv = np.zeros((3, 7))
        jw = np.zeros((3, 7))
        for j in range(link + 1):
            z = frames[j + 1][:3, 2]
            o = frames[j + 1][:3, 3]
            jv[:, j] = np.cross(z, com - o)
            jw[:, j] = z
        inertia_world = rot @ model.inertia[link] @ rot.T
        m += model.mass[link] * jv.T @ jv + jw.T @ inertia_world @ jw
    return m


def potential(model, q):
    frames = forward_kinematics(model.dh, q)
    u = 0.0
    for link in range(7):
        pose = frames[link + 1]
        com = pose[:3, :3] @ model.com[link] + pose[:3, 3]
        u -= model.mass[link] * model.gravity_vector @ com
    return u


def gravity(model, q):
    g = np.zeros(7)
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = EPS
        g[k] = (potential(model, q + dq) - potential(model, q - dq)) / (2 * EPS)
    return g


def mass_matrix_derivatives(mass_matrix_fn, q):
    """dM/dq_k for k = 0..6, (7, 7, 7), by central differences of any M(q)."""
    d = np.zeros((7, 7, 7))
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = EPS
        d[k] = (mass_matrix_fn(q + dq) - mass_matrix_fn(q - dq)) / (2 * EPS)
    return d


def coriolis_matrix(mass_matrix_fn, q, qd):
    """C(q, qd) with C qd = V, from Christoffel symbols of the first kind."""
    dm = mass_matrix_derivatives(mass_matrix_fn, q)   # dm[k, i, j] = dM_ij / dq_k
    c = np.zeros((7, 7))
    for i in range(7):
        for j in range(7):
            c[i, j] = 0.5 * sum((dm[k, i, j] + dm[j, i, k] - dm[i, j, k]) * qd[k]
                                for k in range(7))
    return c

"""The disturbance observer inside a JointController (core/control/observer.py)."""
import numpy as np

from exo_rmrctc.core.control.joint import JointController
from exo_rmrctc.core.control.reference import ModelSample

LIMIT = np.full(7, 1e6)


def test_observer_estimates_and_cancels_an_unknown_torque():
    # Unit inertia on every joint, no PID and no feed-forward: the only control is the
    # observer's, so the command must converge to minus the unknown constant torque d at the
    # observer's time constant 1 / g (g = 2 pi 20 Hz, 8 ms). The uncancelled part d exp(-g t)
    # leaves the plant drifting at d / g, which only a PID would bring back.
    dt, d = 1e-3, np.array([3.0, -1.0, 0.5, 0.0, 2.0, -4.0, 1.0])
    zero = np.zeros(7)
    jc = JointController(zero, zero, zero, np.full(7, 100.0), dt, observer_hz=20.0)
    sample = ModelSample(0.0, zero, zero, zero, zero, np.eye(7))
    v = np.zeros(7)
    for k in range(500):
        tau = jc.step(k * dt, sample, zero, v).copy()
        v = v + (tau + d) * dt
    np.testing.assert_allclose(jc.disturbance_estimate, d, atol=1e-6)
    np.testing.assert_allclose(tau, -d, atol=1e-6)
    # (discrete: tau_c is the previous period's command, which adds about g dt = 13 %)
    np.testing.assert_allclose(v, d / (2 * np.pi * 20.0), rtol=0.2)
    without = JointController(zero, zero, zero, np.full(7, 100.0), dt)
    np.testing.assert_array_equal(without.step(0.0, sample, zero, v), zero)


def test_saturated_observer_takes_what_was_applied_and_does_not_wind_up():
    # An unknown torque beyond the effort limit on an inertia of 2 (weighted, so the applied
    # acceleration is the saturated torque through M_hat^-1): the observer's estimate is
    # what the plant does beyond the applied command, d / 2 rad/s^2, and stays there while
    # the command stays at its limit, instead of growing with the command it asked for
    dt, d, limit = 1e-3, 5.0, 2.0
    zero = np.zeros(7)
    mass = 2.0 * np.eye(7) + 0.1 * (np.ones((7, 7)) - np.eye(7))
    jc = JointController(zero, zero, zero, np.full(7, limit), dt, inertia_weighted=True,
                         observer_hz=20.0, observer_delay=0)
    sample = ModelSample(0.0, zero, zero, zero, zero, mass)
    v = np.zeros(7)
    for k in range(2000):
        tau = jc.step(k * dt, sample, zero, v).copy()
        v = v + np.linalg.solve(mass, tau + d) * dt
    np.testing.assert_allclose(tau, -limit)
    np.testing.assert_allclose(jc.disturbance_estimate, np.linalg.solve(mass, np.full(7, d)),
                               rtol=1e-6)

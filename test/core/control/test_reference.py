"""Loop 1: the reference model (core/control/reference.py)."""
import numpy as np
import pytest

from exo_rmrctc.core.control.joint import JointController
from exo_rmrctc.core.control.reference import ReferenceModel
from exo_rmrctc.core.trajectory import scenario

LIMIT = np.full(7, 1e6)


@pytest.mark.parametrize('coriolis', [False, True])
def test_model_torque_is_computed_torque(paper_model, rng, coriolis):
    rm = ReferenceModel(paper_model, [2025.0] * 7, [90.0] * 7, 0.01, include_coriolis=coriolis)
    q0, qd0 = rng.uniform(-0.3, 0.3, 7), rng.uniform(-1, 1, 7)
    rm.reset(q0, qd0)
    qd, qdd = rng.uniform(-1, 1, 7), rng.uniform(-3, 3, 7)
    s = rm.step(q0 + 0.01, qd, qdd)
    a = qdd + 90.0 * (qd - qd0) + 2025.0 * 0.01
    np.testing.assert_allclose(s.qdd, a)
    expected = paper_model.mass_matrix(q0) @ a + paper_model.gravity(q0)
    if coriolis:
        expected += paper_model.coriolis(q0, qd0)
    np.testing.assert_allclose(s.tau, expected, atol=1e-10)


def test_model_follows_the_reference(paper_model):
    traj = scenario('simultaneous')
    rm = ReferenceModel(paper_model, [2025.0] * 7, [90.0] * 7, 0.01)
    worst = 0.0
    for k in range(800):
        q, qd, qdd = traj.sample_at(k * 0.01)
        worst = max(worst, np.abs(rm.q - q).max())
        rm.step(q, qd, qdd)
    assert worst < 2e-5      # rad: the constant-acceleration update over 10 ms, corrected


def test_model_signal_is_continuous_across_ticks(paper_model, rng):
    rm = ReferenceModel(paper_model, [2025.0] * 7, [90.0] * 7, 0.01)
    rm.reset(rng.uniform(-0.2, 0.2, 7), rng.uniform(-1, 1, 7))
    jc = JointController(np.zeros(7), np.zeros(7), np.zeros(7), LIMIT, 0.001)
    zero = np.zeros(7)
    s0 = rm.step(rng.uniform(-0.2, 0.2, 7), zero, zero)
    jc.step(s0.t + 0.01, s0, zero, zero)        # the old tick's motion, one period on ...
    end_q, end_qd = jc.model_position.copy(), jc.model_velocity.copy()
    s1 = rm.step(zero, zero, zero)              # ... is exactly where the next tick starts
    np.testing.assert_allclose(end_q, s1.q, atol=1e-15)
    np.testing.assert_allclose(end_qd, s1.qd, atol=1e-15)
    hold = JointController(np.zeros(7), np.zeros(7), np.zeros(7), LIMIT, 0.001, hold=True)
    hold.step(s0.t + 0.009, s0, zero, zero)
    np.testing.assert_array_equal(hold.model_position, s0.q)

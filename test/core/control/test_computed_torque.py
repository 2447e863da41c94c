"""CTC as a joint law (core/control/computed_torque.py)."""
import numpy as np

from exo_rmrctc.core.control.computed_torque import ComputedTorque
from exo_rmrctc.core.control.reference import ModelSample

LIMIT = np.full(7, 1e6)


def test_ctc_torque_is_inverse_dynamics_on_the_reference(paper_model, rng):
    ctc = ComputedTorque(paper_model, [100.0] * 7, [20.0] * 7, LIMIT)
    q, qd, qdd = rng.uniform(-0.3, 0.3, 7), rng.uniform(-1, 1, 7), rng.uniform(-3, 3, 7)
    np.testing.assert_allclose(ctc.step(0.0, ModelSample(0.0, q, qd, qdd, None), q, qd),
                               paper_model.inverse_dynamics(q, qd, qdd), atol=1e-10)


def test_ctc_moves_the_reference_sample_to_its_time(paper_model, rng):
    # the model node hands CTC the reference at its ticks; between them CTC moves it with its
    # own acceleration, as the joint controller moves a model tick
    ctc = ComputedTorque(paper_model, [100.0] * 7, [20.0] * 7, LIMIT)
    q, qd, qdd = rng.uniform(-0.3, 0.3, 7), rng.uniform(-1, 1, 7), rng.uniform(-3, 3, 7)
    dt = 0.004
    q_t, qd_t = q + qd * dt + 0.5 * qdd * dt * dt, qd + qdd * dt
    np.testing.assert_allclose(ctc.step(dt, ModelSample(0.0, q, qd, qdd, None), q_t, qd_t),
                               paper_model.inverse_dynamics(q_t, qd_t, qdd), atol=1e-10)
    np.testing.assert_allclose(ctc.model_position, q_t, atol=1e-15)

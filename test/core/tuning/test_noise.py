"""The encoder's quantization through the sampled loop (core/tuning/noise.py), against the real
controller kernel reading a quantized Encoder on a moving leg."""
import numpy as np
import pytest

from exo_rmrctc.core.control.joint import JointController
from exo_rmrctc.core.control.reference import ModelSample
from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.plants.sensors import CommandDelay
from exo_rmrctc.core.plants.sensors import Encoder
from exo_rmrctc.core.tuning import noise
from exo_rmrctc.core.tuning import stability


@pytest.mark.parametrize('order, filter_hz', [(1, 200.0), (2, 50.0)])
def test_noise_gain_predicts_the_torque_noise_of_the_kernel(order, filter_hz):
    # The leg and the model move together at a constant velocity, so the encoder's readings
    # sweep through its steps and the loop sees only their error; what the kernel commands
    # is then the quantization through the loop, which noise_gain predicts as white noise.
    h, bits, delay, assumed = 1e-3, 16, 1, 1
    q0 = np.radians([10, 30, 5, 40, 5, 10, 5])
    m = LowerLimbModel(Subject.paper()).mass_matrix(q0)
    kp, kv = [1600.0] * 7, [80.0] * 7
    jc = JointController(kp, [0.0] * 7, kv, [1e9] * 7, h, inertia_weighted=True,
                         observer_hz=20.0, observer_delay=assumed, velocity_filter_hz=filter_hz,
                         observer_order=order)
    predicted = noise.noise_gain(kp, [0.0] * 7, kv, np.eye(7), m, h, delay,
                                 Encoder(0, filter_hz, h).alpha,
                                 stability.observer_args(20.0, h, assumed, order), bits)
    v = np.linspace(0.21, 0.33, 7)                  # rad/s: no two joints step together
    encoder, commands = Encoder(bits, filter_hz, h), CommandDelay(delay)
    p, w = q0.copy(), v.copy()
    encoder.reset(p, w)
    zero = np.zeros(7)
    sample = ModelSample(0.0, q0, v, zero, zero, mass=m)
    m_inv = np.linalg.inv(m)
    torques = []
    for k in range(6000):
        torques.append(jc.step(k * h, sample, *encoder.measure(p, w)).copy())
        acc = m_inv @ commands.step(torques[-1])
        p, w = p + h * w + 0.5 * h * h * acc, w + h * acc
    tau = np.array(torques[1000:])                  # after the start
    level = np.sqrt(np.mean((tau - tau.mean(axis=0)) ** 2, axis=0))
    step = np.sqrt(np.mean(np.diff(tau, axis=0) ** 2, axis=0))
    np.testing.assert_allclose(level, predicted.torque_rms, rtol=0.25)
    np.testing.assert_allclose(step, predicted.step_rms, rtol=0.25)


def test_a_second_order_q_filter_quiets_the_observer():
    h, m = 1e-3, LowerLimbModel(Subject.paper()).mass_matrix(np.radians([0, 30, 0, 30, 0, 0, 0]))

    def gain(order):
        return noise.noise_gain([1600.0] * 7, [0.0] * 7, [80.0] * 7, np.eye(7), m, h, 1,
                                Encoder(0, 200.0, h).alpha,
                                stability.observer_args(25.0, h, 2, order), 18).step_rms

    assert np.all(gain(2) < 0.5 * gain(1))


def test_the_quantum_of_an_encoder():
    assert noise.quantum(18) == pytest.approx(2 * np.pi / 262144)

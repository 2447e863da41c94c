"""Loop 2: Eq 54 and its variants as a JointController (core/control/joint.py)."""
import numpy as np
import pytest

from exo_rmrctc.core.control.joint import JointController
from exo_rmrctc.core.control.reference import ModelSample
from exo_rmrctc.core.model.friction import FrictionModel

LIMIT = np.full(7, 1e6)


def test_eq54_terms(rng):
    kp, ki, kv = rng.uniform(1, 10, (3, 7))
    fr = FrictionModel.from_peak_torque(rng.uniform(1, 20, 7), 0.1)
    jc = JointController(kp, ki, kv, LIMIT, 0.001, friction=fr)
    s = ModelSample(0.0, rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), np.zeros(7),
                    rng.uniform(-5, 5, 7))
    qp, qdp = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
    tau = jc.step(0.0, s, qp, qdp).copy()
    e, ed = s.q - qp, s.qd - qdp
    expected = s.tau + kp * e + ki * e * 0.001 + kv * ed + fr.torque(s.qd)
    np.testing.assert_allclose(tau, expected, rtol=1e-12)
    np.testing.assert_allclose(jc.friction_feedforward, fr.torque(s.qd))


def test_anti_windup_freezes_the_integral_while_saturated():
    limit = np.full(7, 5.0)
    jc = JointController(np.full(7, 1.0), np.full(7, 100.0), np.zeros(7), limit, 0.001)
    s = ModelSample(0.0, np.full(7, 1.0), np.zeros(7), np.zeros(7), np.zeros(7))
    zero = np.zeros(7)
    for _ in range(2000):                   # error 1 rad: P alone is 1 N m, I grows ...
        tau = jc.step(0.0, s, zero, zero)
    np.testing.assert_allclose(tau, 5.0)    # ... until the output saturates at 5 N m
    frozen = jc.integral.copy()
    np.testing.assert_allclose(frozen, 0.04, atol=1e-3)   # (5 - 1) / 100, not 2 s of error
    s.q[:] = -1.0                            # the error reverses: unwinds at once
    tau = jc.step(0.0, s, zero, zero)
    assert np.all(tau < 5.0) and np.all(jc.integral < frozen)


def test_gains_are_validated():
    with pytest.raises(ValueError, match='kv'):
        JointController(np.ones(7), np.ones(7), [1.0] * 6 + [-2.0], LIMIT, 0.001)
    jc = JointController(np.ones(7), np.ones(7), np.ones(7), LIMIT, 0.001)
    with pytest.raises(ValueError, match='kp'):
        jc.set_gains(kp=[np.nan] * 7)


def _tracking_loop(dt):
    """(controller, encoder, model sample, unknown torque d, q, v) of the stall and jitter
    tests: an inertia-weighted PID with the observer and an encoder's velocity estimate, the
    model moving at 0.5 rad/s from the plant's pose."""
    from exo_rmrctc.core.plants.sensors import Encoder
    zero = np.zeros(7)
    jc = JointController(np.full(7, 400.0), np.full(7, 2000.0), np.full(7, 40.0),
                         np.full(7, 100.0), dt, inertia_weighted=True, observer_hz=20.0,
                         velocity_filter_hz=200.0)
    sample = ModelSample(0.0, zero, np.full(7, 0.5), zero, zero, np.eye(7))
    return (jc, Encoder(0, 200.0, dt), sample, np.array([3.0, -1.0, 0.5, 0.0, 2.0, -4.0, 1.0]),
            np.zeros(7), np.full(7, 0.5))


def _stall_run(sees_the_stall):
    """Max |error| (rad) per period of an inertia-weighted PID with the observer and an
    encoder's velocity estimate following a model at 0.5 rad/s against an unknown torque;
    the host stalls for 9 periods at 0.4 s, and the command computed before it is held.
    sees_the_stall: the controller is handed the states of the stall too (its commands
    held all the same), as an offline run replays a stall."""
    dt = 1e-3
    jc, encoder, sample, d, q, v = _tracking_loop(dt)
    q_read, v_read = encoder.measure(q, v)
    errors = []
    for k in range(800):
        stalled = 400 < k < 410
        if not stalled or sees_the_stall:
            tau = jc.step(k * dt, sample, q_read, v_read).copy()
        if not stalled:
            held = tau
        v = v + (held + d) * dt
        q = q + v * dt
        q_read, v_read = encoder.measure(q, v)
        errors.append(np.abs(q - 0.5 * (k + 1) * dt).max())
    return np.array(errors)


def test_a_state_after_a_stall_steps_the_filters_over_the_whole_stall(monkeypatch):
    # The first state after a stall of the host comes several periods after the last: the
    # controller's integral, observer and velocity estimate step over all of them (its
    # span), so that it ends as one that had seen every state of the stall with its
    # command held (what an offline run with the bag's delays replays). Stepped as one
    # period, the observer takes the stall's motion for a disturbance.
    from exo_rmrctc.core.control import joint
    replayed = _stall_run(sees_the_stall=True)
    missed = _stall_run(sees_the_stall=False)
    np.testing.assert_allclose(missed, replayed, atol=1e-5)
    monkeypatch.setattr(joint, 'MAX_SPAN_PERIODS', 1)     # a span of one period
    one_period = _stall_run(sees_the_stall=False)
    assert np.abs(one_period - replayed)[400:].max() > 1e-3


def _jitter_run(gaps):
    """(times s, max |error| rad) after each state of _tracking_loop's loop when the states come
    `gaps` s apart, the plant integrating and its encoder reading the time that passed."""
    jc, encoder, sample, d, q, v = _tracking_loop(1e-3)
    q_read, v_read = encoder.measure(q, v)
    t, times, errors = 0.0, [], []
    for gap in gaps:
        tau = jc.step(t, sample, q_read, v_read).copy()
        v = v + (tau + d) * gap
        q = q + v * gap
        q_read, v_read = encoder.measure(q, v, gap)
        t += gap
        times.append(t)
        errors.append(np.abs(q - 0.5 * t).max())
    return np.array(times), np.array(errors)


def test_states_that_come_early_and_late_are_stepped_over_the_time_between(monkeypatch):
    # a host that runs the plant's cycles 1.6 and 0.4 ms apart in turn: stepped over the time
    # between its states, the controller tracks as with states each millisecond; stepped a
    # period each, its integral and observer run a third fast and slow in turn
    from exo_rmrctc.core.control import joint
    regular = _jitter_run([1e-3] * 800)
    jittered = _jitter_run([1.6e-3, 0.4e-3] * 400)
    monkeypatch.setattr(joint, 'MAX_SPAN_PERIODS', 0)     # every span one period
    one_period = _jitter_run([1.6e-3, 0.4e-3] * 400)
    def after_start(run):
        return run[1][run[0] >= 0.3].max()
    worst = after_start(regular)
    assert abs(after_start(jittered) - worst) < 0.05 * worst
    assert after_start(one_period) > 1.2 * worst


def test_observer_and_weighted_pid_need_the_model_mass():
    zero = np.zeros(7)
    with pytest.raises(ValueError, match='mass'):
        JointController(zero, zero, zero, np.ones(7), 1e-3, observer_hz=5.0).step(
            0.0, ModelSample(0.0, zero, zero, zero, zero), zero, zero)
    with pytest.raises(ValueError, match='observer_hz must be >= 0'):
        JointController(zero, zero, zero, np.ones(7), 1e-3, observer_hz=-1.0)

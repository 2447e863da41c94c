import numpy as np
import pytest

from exo_rmrctc.core.control.controllers import ComputedTorque
from exo_rmrctc.core.control.controllers import JointController
from exo_rmrctc.core.control.controllers import ModelSample
from exo_rmrctc.core.control.controllers import Rates
from exo_rmrctc.core.control.controllers import ReferenceModel
from exo_rmrctc.core.model.friction import FrictionModel
from exo_rmrctc.core.trajectory import scenario

LIMIT = np.full(7, 1e6)


def test_rates_are_a_base_period_and_an_integer_ratio():
    with pytest.raises(ValueError, match='model_ratio'):
        Rates(0.001, 2.5)
    assert Rates(0.001, 10).model_period == pytest.approx(0.01)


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


def test_gains_are_validated():
    with pytest.raises(ValueError, match='kv'):
        JointController(np.ones(7), np.ones(7), [1.0] * 6 + [-2.0], LIMIT, 0.001)
    jc = JointController(np.ones(7), np.ones(7), np.ones(7), LIMIT, 0.001)
    with pytest.raises(ValueError, match='kp'):
        jc.set_gains(kp=[np.nan] * 7)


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
    from exo_rmrctc.core.control import controllers
    replayed = _stall_run(sees_the_stall=True)
    missed = _stall_run(sees_the_stall=False)
    np.testing.assert_allclose(missed, replayed, atol=1e-5)
    monkeypatch.setattr(controllers, 'MAX_SPAN_PERIODS', 1)     # a span of one period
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
    from exo_rmrctc.core.control import controllers
    regular = _jitter_run([1e-3] * 800)
    jittered = _jitter_run([1.6e-3, 0.4e-3] * 400)
    monkeypatch.setattr(controllers, 'MAX_SPAN_PERIODS', 0)     # every span one period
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

"""The sampled loops as discrete closed loops, against the controllers' own kernels
(core/tuning/stability.py)."""
import pathlib

import numpy as np
import pytest

from exo_rmrctc.core.control.joint import JointController
from exo_rmrctc.core.control.reference import ModelSample
from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.params import DESIGNED
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.tuning import stability

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'
# the shipped real-time gains (config/realtime.yaml): the design for REALTIME_DELAY periods
REALTIME = load_config(CONFIG / 'realtime.yaml')
PAPER_PID = ([1e4] * 7, [250.0] * 7, [55e3, 50e3, 5500.0, 300.0, 5500.0, 5500.0, 5500.0])


@pytest.mark.parametrize('delay', [0, 1, 3])
def test_discrete_model_matches_the_controller_on_an_inertia(delay):
    # The analysis' closed-loop matrix against the real controller kernel driving an exact
    # zero-order-hold inertia: the same error sequence, step for step.
    j, h = 0.05, 1e-3
    kp, ki, kv = 300.0, 4000.0, 5.0
    a = stability.pid_closed_loop(kp, ki, kv, j, h, delay)
    x = np.zeros(a.shape[0])
    x[0] = 0.01                                   # plant 10 mrad off the model
    jc = JointController([kp] * 7, [ki] * 7, [kv] * 7, [1e9] * 7, h)
    zero = np.zeros(7)
    sample = ModelSample(0.0, zero, zero, zero, zero)
    p, w = 0.01, 0.0
    queue = [0.0] * delay            # commands computed but not yet in effect
    for _ in range(200):
        u = jc.step(0.0, sample, np.full(7, p), np.full(7, w))[0]
        queue.append(u)
        applied = queue.pop(0)
        p, w = p + h * w + h * h / (2 * j) * applied, w + h / j * applied
        x = a @ x
        assert x[0] == pytest.approx(p, abs=1e-12)
        assert x[1] == pytest.approx(w, abs=1e-10)


@pytest.mark.parametrize('delay', [0, 2])
def test_coupled_model_matches_the_controllers_on_a_coupled_inertia(delay):
    # All seven joint controllers driving one exact zero-order-hold inertia M (a real pose's
    # mass matrix, full coupling) against coupled_closed_loop, step for step.
    from exo_rmrctc.core.model.dynamics import LowerLimbModel
    h = 1e-3
    m = LowerLimbModel(Subject.paper()).mass_matrix(np.radians([10, 30, 5, 40, 5, 10, 5]))
    m_inv = np.linalg.inv(m)
    kp, ki, kv = DESIGNED['joint_controller']['kp'], DESIGNED['joint_controller']['ki'], \
        DESIGNED['joint_controller']['kv']
    a = stability.coupled_closed_loop(kp, ki, kv, m_inv, h, delay)
    x = np.zeros(a.shape[0])
    p = np.linspace(-0.01, 0.01, 7)
    w = np.zeros(7)
    x[:7] = p
    jc = JointController(kp, ki, kv, [1e9] * 7, h)
    zero = np.zeros(7)
    sample = ModelSample(0.0, zero, zero, zero, zero)
    queue = [zero] * delay
    for _ in range(300):
        queue.append(jc.step(0.0, sample, p, w).copy())   # step reuses its buffer
        applied = queue.pop(0)
        acc = m_inv @ applied
        p, w = p + h * w + 0.5 * h * h * acc, w + h * acc
        x = a @ x
        np.testing.assert_allclose(x[:7], p, atol=1e-12)
        np.testing.assert_allclose(x[7:14], w, atol=1e-10)


@pytest.mark.parametrize('delay', [0, 1, 3])
def test_filtered_velocity_model_matches_encoder_delay_and_controllers(delay):
    # The realistic loop: positions read by core.plants.sensors.Encoder with its velocity estimate
    # (no quantisation, so the loop is linear), the commands through CommandDelay, all seven
    # controllers on one exact zero-order-hold inertia: coupled_closed_loop step for step.
    from exo_rmrctc.core.model.dynamics import LowerLimbModel
    from exo_rmrctc.core.plants.sensors import CommandDelay
    from exo_rmrctc.core.plants.sensors import Encoder
    h = 1e-3
    m_inv = np.linalg.inv(LowerLimbModel(Subject.paper()).mass_matrix(
        np.radians([10, 30, 5, 40, 5, 10, 5])))
    kp, ki, kv = (REALTIME['joint_controller'][k] for k in ('kp', 'ki', 'kv'))
    encoder = Encoder(0, 150.0, h)
    a = stability.coupled_closed_loop(kp, ki, kv, m_inv, h, delay, velocity_alpha=encoder.alpha)
    p = np.linspace(-0.01, 0.01, 7)
    w = np.zeros(7)
    x = np.zeros(a.shape[0])
    x[:7] = x[21:28] = p                          # at rest off the model: p_prev = p, v = 0
    encoder.reset(p, w)
    commands = CommandDelay(delay)
    jc = JointController(kp, ki, kv, [1e9] * 7, h)
    zero = np.zeros(7)
    sample = ModelSample(0.0, zero, zero, zero, zero)
    for k in range(300):
        u = jc.step(0.0, sample, *encoder.measure(p, w))
        applied = commands.step(u)
        if k < delay:
            applied = zero          # the matrix starts with no held commands; CommandDelay
            #                         holds its first one (brakes), which the test skips
        acc = m_inv @ applied
        p, w = p + h * w + 0.5 * h * h * acc, w + h * acc
        x = a @ x
        np.testing.assert_allclose(x[:7], p, atol=1e-12)
        np.testing.assert_allclose(x[7:14], w, atol=1e-10)


def test_inertia_weighted_model_matches_the_weighted_controllers():
    # pid_inertia 'model': the PID's acceleration through the model's M_hat, on a plant of
    # another subject (M): the loop coupled_closed_loop sees is M^-1 M_hat, step for step
    from exo_rmrctc.core.model.dynamics import LowerLimbModel
    h, q = 1e-3, np.radians([10, 30, 5, 40, 5, 10, 5])
    m_hat = LowerLimbModel(Subject.paper()).mass_matrix(q)
    m = LowerLimbModel(Subject.from_weight_height(weight_lb=190, height_in=72).with_payload(
        2.0)).mass_matrix(q)
    kp, ki, kv = [6855.0] * 7, [93140.0] * 7, [168.2] * 7
    a = stability.coupled_closed_loop(kp, ki, kv, np.linalg.solve(m, m_hat), h, 1)
    p, w = np.linspace(-0.01, 0.01, 7), np.zeros(7)
    x = np.zeros(a.shape[0])
    x[:7] = p
    jc = JointController(kp, ki, kv, [1e9] * 7, h, inertia_weighted=True)
    zero = np.zeros(7)
    sample = ModelSample(0.0, zero, zero, zero, zero, m_hat)
    held = zero
    for _ in range(300):
        u = jc.step(0.0, sample, p, w).copy()
        acc = np.linalg.solve(m, held)
        p, w = p + h * w + 0.5 * h * h * acc, w + h * acc
        held = u
        x = a @ x
        np.testing.assert_allclose(x[:7], p, atol=1e-12)
    with pytest.raises(ValueError, match='mass matrix'):
        jc.step(0.0, ModelSample(0.0, zero, zero, zero, zero), p, w)


def test_per_joint_stability_does_not_imply_coupled_stability(workspace):
    # The previous real-time gains: designed joint by joint for 8 periods of delay, every
    # joint's loop stable with a gain margin of 2 - and the coupled loop unstable at nominal
    # gains from 4 periods on (the knee-ankle mode that saturated real-time runs).
    old = ([126.4, 1269.0, 3.697, 218.2, 14.61, 7.484, 2.682],
           [221.9, 6723.0, 2.685, 957.1, 66.42, 27.01, 9.37],
           [23.99, 79.87, 1.697, 16.58, 1.071, 0.6913, 0.256])
    for j in range(7):
        r = stability.analyse_pid('j', old[0][j], old[1][j], old[2][j], workspace.j_min[j],
                              workspace.j_max[j], 1e-3, delay=8)
        assert r.stable and r.gain_margin >= 2.0
    c = stability.coupled_worst(*old, workspace.inverse, 1e-3, [4], factors=(1.0,),
                            first_unstable=True)
    assert not c.stable


def test_table5_gains_are_unstable_as_sampled_loops(workspace):
    j_min, j_max = workspace.j_min, workspace.j_max
    for j in range(7):
        r = stability.analyse_pid('j', PAPER_PID[0][j], PAPER_PID[1][j], PAPER_PID[2][j],
                              j_min[j], j_max[j], 1e-3, delay=1)
        assert not r.stable
        r = stability.analyse_pid('j', PAPER_PID[0][j], PAPER_PID[1][j], PAPER_PID[2][j],
                              j_min[j], j_max[j], 1e-3, delay=0)
        assert r.stable == (j == 3)      # knee flexion alone (Kv = 300) survives no delay ...
    assert not stability.coupled_worst(*PAPER_PID, workspace.inverse, 1e-3, [0], factors=(1.0,),
                                   first_unstable=True).stable   # ... but not coupled
    assert not stability.analyse_model('j', 500.0, 7500.0, 1e-2).stable
    assert not stability.analyse_model('j', 7500.0, 500.0, 1e-2).stable   # swapped: still not
    # ... while in continuous time (Tables 3-4) any positive gains are stable:
    kp, ki, kv = PAPER_PID[0][0], PAPER_PID[1][0], PAPER_PID[2][0]
    roots = np.roots([j_max[0], kv, kp, ki])
    assert np.all(roots.real < 0)


@pytest.mark.parametrize('weighted, delay, assumed, filter_hz, order', [
    (False, 1, 1, 200.0, 1), (True, 2, 1, 200.0, 1), (False, 0, 2, 200.0, 1),
    (True, 3, 3, 200.0, 1), (True, 1, 1, 0.0, 1), (False, 2, 0, 0.0, 1), (True, 1, 2, 50.0, 2),
    (False, 2, 1, 0.0, 2)])
def test_observer_model_matches_the_observer_on_a_mismatched_plant(weighted, delay, assumed,
                                                                   filter_hz, order):
    # The disturbance observer in the coupled loop: the real controller kernel (Eq 54's PID or
    # the inertia-weighted one, with the observer through the model's M_hat) reading an
    # Encoder's velocity estimate (or the exact velocity), its commands through CommandDelay,
    # its Q filter of either order, on an exact zero-order-hold plant of another subject (M):
    # coupled_closed_loop step for step, its command units torque (plant M^-1, observer
    # M_hat) or acceleration (M^-1 M_hat, I).
    from exo_rmrctc.core.model.dynamics import LowerLimbModel
    from exo_rmrctc.core.plants.sensors import CommandDelay
    from exo_rmrctc.core.plants.sensors import Encoder
    h, q = 1e-3, np.radians([10, 30, 5, 40, 5, 10, 5])
    m_hat = LowerLimbModel(Subject.paper()).mass_matrix(q)
    m = LowerLimbModel(Subject.from_weight_height(weight_lb=190, height_in=72).with_payload(
        2.0)).mass_matrix(q)
    if weighted:
        kp, ki, kv = [2000.0] * 7, [20000.0] * 7, [90.0] * 7
        plant, mo = np.linalg.solve(m, m_hat), np.eye(7)
    else:
        kp, ki, kv = (REALTIME['joint_controller'][k] for k in ('kp', 'ki', 'kv'))
        plant, mo = np.linalg.inv(m), m_hat
    jc = JointController(kp, ki, kv, [1e9] * 7, h, inertia_weighted=weighted,
                         observer_hz=15.0, observer_delay=assumed, velocity_filter_hz=filter_hz,
                         observer_order=order)
    encoder = Encoder(0, filter_hz, h)
    a = stability.coupled_closed_loop(kp, ki, kv, plant, h, delay,
                                  velocity_alpha=encoder.alpha if filter_hz else None,
                                  observer=(jc.observer_alpha, mo, assumed, order))
    p, w = np.linspace(-0.01, 0.01, 7), np.zeros(7)
    x = np.zeros(a.shape[0])
    x[:7] = p                                    # at rest off the model
    if filter_hz:
        x[21:28] = p                             # ... and read there before
    encoder.reset(p, w)
    commands = CommandDelay(delay)
    zero = np.zeros(7)
    sample = ModelSample(0.0, zero, zero, zero, zero, mass=m_hat)
    m_inv = np.linalg.inv(m)
    for k in range(300):
        applied = commands.step(jc.step(0.0, sample, *encoder.measure(p, w)).copy())
        if k < delay:
            applied = zero                       # the matrix starts with no held command
        acc = m_inv @ applied
        p, w = p + h * w + 0.5 * h * h * acc, w + h * acc
        x = a @ x
        np.testing.assert_allclose(x[:7], p, atol=1e-12)
        np.testing.assert_allclose(x[7:14], w, atol=1e-10)


@pytest.mark.parametrize('model_payload_kg, delay, stable', [(1.0, 3, False), (0.0, 3, True),
                                                              (1.0, 1, True)])
def test_observer_analysis_predicts_the_simulated_loop(model_payload_kg, delay, stable):
    # rmrctc-observer holding the start pose on Table 6's lightest corner (150 lb, 50 in):
    # with a foot payload the model is told of but the leg does not carry and three periods
    # of delay, the coupled analysis with the observer finds a pole outside the unit circle,
    # and the simulated leg leaves the pose by degrees; without the false payload, or with
    # one period of delay, it calls the loop stable and the leg settles on the pose. The
    # plant is without friction, as the analysis is: the unstable mode is the ankle's, whose
    # breakaway torque would hold the joint still at rest and hide it
    from exo_rmrctc.config import load_setup
    from exo_rmrctc.config import packaged
    from exo_rmrctc.core.discrete import estimate_gains
    from exo_rmrctc.core.simulator import simulate
    setup = load_setup(load_config(packaged('realistic.yaml'), {
        '/**': {'amplitude_deg': [0.0] * 7, 'model_payload_kg': model_payload_kg,
                'controller': 'rmrctc-observer'},
        'plant_simulator': {'plant_subject': 'weight_height', 'plant_weight_lb': 150.0,
                            'plant_height_in': 50.0, 'payload_kg': 0.0,
                            'delay_periods': delay, 'friction_scale': 0.0}}))
    jc, h, q0 = setup.config['joint_controller'], 1e-3, np.zeros(7)
    plant = np.linalg.solve(setup.plant_model.mass_matrix(q0), setup.model.mass_matrix(q0))
    report = stability.coupled_worst(
        jc['observer_kp'], np.zeros(7), jc['observer_kv'], [plant], h, [delay],
        factors=(1.0,), velocity_alpha=estimate_gains(jc['velocity_filter_hz'], h),
        observer=stability.observer_args(jc['observer_hz'], h, jc['observer_delay_periods'],
                                         jc['observer_order']))
    assert report.stable == stable
    error = np.degrees(np.abs(simulate(setup, duration=4.0).error))
    if stable:
        assert error[-500:].max() < 0.01 and error.max() < 0.5
    else:
        assert error[-500:].max() > 1.0


def test_ctc_analysis_with_the_velocity_filter_predicts_the_simulated_leg():
    # CTC reads the encoder's velocity estimate as the PID does: behind a 30 Hz filter the
    # analysis calls 43840 1/s^2, 418.8 1/s unstable and the simulated leg leaves the
    # trajectory by degrees; the gains designed with the filter are stable and track
    from exo_rmrctc.config import load_setup
    from exo_rmrctc.config import packaged
    from exo_rmrctc.core.discrete import filter_alpha
    from exo_rmrctc.core.simulator import simulate
    from exo_rmrctc.core.tuning.design import design_pd
    h = 1e-3
    alpha = filter_alpha(30.0, h)
    kp, kv, _omega = design_pd(h, delay=1, velocity_alpha=alpha)
    for gains, stable in (((43840.0, 418.8), False), ((kp, kv), True)):
        radius = max(stability.spectral_radius(stability.ctc_closed_loop(*gains, h, d, alpha))
                     for d in (0, 1))
        assert (radius < 1.0) == stable
        setup = load_setup(load_config(packaged('realistic.yaml'), {
            '/**': {'controller': 'ctc', 'velocity_filter_hz': [30.0] * 7,
                    'scenario': 'simultaneous'},
            'joint_controller': {'ctc_kp': [gains[0]] * 7, 'ctc_kv': [gains[1]] * 7}}))
        error = np.degrees(np.abs(simulate(setup, duration=1.0).error)).max()
        assert (error < 1.0) == stable, error

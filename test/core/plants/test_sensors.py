"""The hardware effects of the realistic conditions: encoder, velocity estimate, delay."""
import math

import numpy as np
import pytest

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.plants.sensors import CommandDelay
from exo_rmrctc.core.plants.sensors import Encoder
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate


def test_encoder_reads_positions_to_its_resolution():
    enc = Encoder(12, 0.0, 1e-3)
    lsb = 2 * math.pi / 4096
    q = np.array([0.0, 0.4 * lsb, 0.6 * lsb, -2.51 * lsb, 1.0])
    read, vel = enc.measure(q, np.arange(5.0))
    np.testing.assert_allclose(read / lsb, np.round(q / lsb), atol=1e-9)
    assert np.all(np.abs(read - q) <= 0.5 * lsb + 1e-15)
    np.testing.assert_array_equal(vel, np.arange(5.0))      # exact velocity without a filter
    exact = Encoder(0, 0.0, 1e-3)
    assert exact.exact
    np.testing.assert_array_equal(exact.measure(q, q)[0], q)


def test_velocity_estimate_is_a_filtered_difference():
    dt, cutoff = 1e-3, 50.0
    enc = Encoder(0, cutoff, dt)
    alpha = 1 - math.exp(-2 * math.pi * cutoff * dt)
    assert enc.alpha == pytest.approx(alpha)
    enc.reset(np.zeros(1), np.zeros(1))
    for k in range(1, 200):               # a ramp of 0.3 rad/s from rest: first-order step
        _q, v = enc.measure(np.array([0.3 * k * dt]), np.array([123.0]))
        assert v[0] == pytest.approx(0.3 * (1 - (1 - alpha) ** k), rel=1e-9)
    # quantised positions: the estimate of a slow ramp averages the encoder's steps
    enc = Encoder(14, 20.0, dt)
    enc.reset(np.zeros(1), np.zeros(1))
    est = [enc.measure(np.array([0.05 * k * dt]), np.zeros(1))[1][0] for k in range(3000)]
    assert abs(np.mean(est[1000:]) - 0.05) < 0.005


def test_each_joint_estimates_its_velocity_with_its_own_cutoff():
    # a cutoff per joint gives each joint the estimate one cutoff would, also over a late
    # reading (the estimate takes the time that passed)
    dt, cutoffs = 1e-3, [30.0, 80.0, 200.0]
    per_joint = Encoder(18, cutoffs, dt)
    alone = [Encoder(18, f, dt) for f in cutoffs]
    rng = np.random.default_rng(3)
    q = np.zeros(3)
    for k in range(300):
        q = q + rng.normal(0.0, 1e-3, 3)
        late = 2.5 * dt if k % 50 == 49 else None
        _read, v = per_joint.measure(q, np.zeros(3), late)
        for j, enc in enumerate(alone):
            assert v[j] == enc.measure(q[j:j + 1], np.zeros(1), late)[1][0]
    assert per_joint.alpha[0] < per_joint.alpha[1] < per_joint.alpha[2]


@pytest.mark.parametrize('cutoffs', [[0.0, 50.0], [-1.0, 50.0], [math.nan, 50.0]])
def test_an_estimate_on_some_joints_only_is_refused(cutoffs):
    with pytest.raises(ValueError, match=r'velocity_filter_hz must be 0 on every joint or > 0 '
                                         r'on every joint \(velocity_filter_hz: \['):
        Encoder(18, cutoffs, 1e-3)


def test_fixed_delay_shifts_commands_and_holds_the_first():
    delay = CommandDelay(2)
    out = [delay.step(np.array([float(k)]))[0] for k in range(6)]
    assert out == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]
    assert [CommandDelay(0).step(np.array([5.0]))[0]] == [5.0]


def test_variable_delay_never_goes_back_in_time():
    # delays 3, 1, ... : the command from step 1 takes effect at step 2, before the one from
    # step 0 (due at 3), which then never acts
    delay = CommandDelay([3, 1, 1, 1, 1, 1])
    out = [delay.step(np.array([float(k)]))[0] for k in range(6)]
    assert out == [0.0, 0.0, 1.0, 2.0, 3.0, 4.0]


def test_delays_must_be_whole_periods():
    with pytest.raises(ValueError, match='delays must'):
        CommandDelay([1, -1])


def test_simulated_command_acts_delay_periods_late():
    base = {'/**': {'scenario': 'simultaneous'}}
    result = simulate(build_setup(load_config(overrides=dict(base, plant_simulator={
        'delay_periods': 3}))), 'rmrctc', duration=0.5)
    np.testing.assert_array_equal(result.tau_applied[3:], result.tau_cmd[:-3])
    ideal = simulate(build_setup(load_config(overrides=base)), 'rmrctc', duration=0.5)
    np.testing.assert_array_equal(ideal.tau_applied, ideal.tau_cmd)


def test_coarse_encoder_degrades_tracking_in_the_simulator():
    base = {'/**': {'scenario': 'simultaneous'}}
    fine = simulate(build_setup(load_config(overrides=base)), 'rmrctc', duration=1.0)
    coarse = simulate(build_setup(load_config(overrides=dict(base, plant_simulator={
        'encoder_bits': 10}))), 'rmrctc', duration=1.0)
    lsb = 2 * math.pi / 1024
    # the controller holds the leg within about an encoder step of the model, not better
    assert np.abs(coarse.error).max() > 5 * np.abs(fine.error).max()
    assert np.abs(coarse.error).max() < 4 * lsb

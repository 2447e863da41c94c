import numpy as np
import pytest

from exo_rmrctc.core.model.friction import friction_potential_kernel
from exo_rmrctc.core.model.friction import FrictionModel


@pytest.fixture(params=[0.01, 0.1])
def friction(request):
    # Table 5's rule on a spread of peak torques; omega_brk 0.01 rad/s is Fig. 7's stiff case.
    return FrictionModel.from_peak_torque([40.0, 30.0, 5.0, 12.0, 2.0, 4.0, 1.0],
                                          breakaway_velocity=request.param)


def test_odd(friction, rng):
    w = rng.uniform(-2, 2, (50, 7))
    np.testing.assert_allclose(friction.torque(-w), -friction.torque(w), atol=1e-12)
    np.testing.assert_array_equal(friction.torque(np.zeros(7)), np.zeros(7))


def test_peak_is_breakaway_at_breakaway_velocity_without_viscous(friction):
    f0 = FrictionModel(friction.breakaway, friction.coulomb, friction.breakaway_velocity,
                       np.zeros(7))
    w_brk = friction.breakaway_velocity
    np.testing.assert_allclose(f0.torque(w_brk), friction.breakaway, rtol=1e-8)
    grid = np.linspace(0, 20, 200001)[:, None] * w_brk       # 0 .. 20 w_brk, fine steps
    torque = f0.torque(grid)
    np.testing.assert_allclose(torque.max(axis=0), friction.breakaway, rtol=1e-6)
    peak_at = grid[torque.argmax(axis=0), np.arange(7)]
    np.testing.assert_allclose(peak_at, w_brk, rtol=2e-3)


def test_tends_to_coulomb_plus_viscous(friction):
    w = np.full(7, 100.0 * friction.breakaway_velocity[0])
    np.testing.assert_allclose(friction.torque(w), friction.coulomb + friction.viscous * w,
                               rtol=1e-9)


def test_continuous_and_slope_matches_finite_differences(friction, rng):
    w = rng.uniform(-0.2, 0.2, (100, 7))
    h = 1e-7
    torque, slope = friction.torque_and_slope(w)
    fd = (friction.torque(w + h) - friction.torque(w - h)) / (2 * h)
    np.testing.assert_allclose(slope, fd, rtol=1e-5, atol=1e-3)
    # continuity: a step of 1e-9 rad/s changes the torque by at most slope_max * 1e-9
    jump = np.abs(friction.torque(w + 1e-9) - torque)
    assert jump.max() < 1e-9 * np.abs(slope).max() * 1.01 + 1e-12


def test_potential_is_the_integral(friction, rng):
    args = friction.as_tuple()
    for _ in range(20):
        w = rng.uniform(-0.5, 0.5, 7)
        grad = np.zeros(7)
        for j in range(7):
            dw = np.zeros(7)
            dw[j] = 1e-6
            grad[j] = (friction_potential_kernel(w + dw, *args)
                       - friction_potential_kernel(w - dw, *args)) / 2e-6
        np.testing.assert_allclose(grad, friction.torque(w), rtol=1e-5, atol=1e-6)


def test_max_negative_slope_bounds_the_falling_slope(friction):
    w = np.linspace(0, 10, 100001)[:, None] * friction.breakaway_velocity
    _, slope = friction.torque_and_slope(w)
    worst = np.maximum(0.0, -slope.min(axis=0))
    assert np.all(worst <= friction.max_negative_slope() * (1 + 1e-9))
    np.testing.assert_allclose(worst, friction.max_negative_slope(), rtol=0.05)


def test_slope_at_zero_speed_is_about_1_08_peak_over_breakaway_velocity(friction):
    """With Table 5's rule the stiffness at rest is (0.05 sqrt(e) + 1) T_peak / w_brk + f,
    almost all of it the Coulomb term's tanh (docs/model.md)."""
    peak = np.array([40.0, 30.0, 5.0, 12.0, 2.0, 4.0, 1.0])
    _torque, slope = friction.torque_and_slope(np.zeros(7))
    expected = (0.05 * np.sqrt(np.e) + 1.0) * peak / friction.breakaway_velocity + 0.1
    np.testing.assert_allclose(slope, expected, rtol=1e-12)
    np.testing.assert_allclose((slope - 0.1) * friction.breakaway_velocity / peak, 1.0824,
                               atol=1e-4)


def test_table5_rule():
    f = FrictionModel.from_peak_torque([10.0, -20.0], breakaway_velocity=0.1)
    np.testing.assert_allclose(f.coulomb, [1.0, 2.0])
    np.testing.assert_allclose(f.breakaway, [1.5, 3.0])
    np.testing.assert_allclose(f.viscous, [0.1, 0.1])


@pytest.mark.parametrize('kwargs, field', [
    (dict(breakaway=[1.0], coulomb=[2.0], breakaway_velocity=[0.1], viscous=[0.1]), 'breakaway'),
    (dict(breakaway=[1.0], coulomb=[0.5], breakaway_velocity=[0.0], viscous=[0.1]),
     'breakaway_velocity'),
    (dict(breakaway=[1.0], coulomb=[0.5], breakaway_velocity=[0.1], viscous=[np.nan]),
     'viscous'),
    (dict(breakaway=[1.0, 1.0], coulomb=[0.5], breakaway_velocity=[0.1], viscous=[0.1]),
     'shapes'),
])
def test_bad_parameters_rejected(kwargs, field):
    with pytest.raises(ValueError, match=field):
        FrictionModel(**kwargs)

import numpy as np
import pytest

from exo_rmrctc.core.model.friction import FrictionModel
from exo_rmrctc.core.plants.builtin import Plant

PEAK = np.array([25.0, 35.0, 3.0, 12.0, 1.0, 2.0, 0.5])   # about the protocol's T_peak


def _open_loop(model, friction, duration, dt=1e-3, reference_steps=0):
    """Gravity hold plus a 1.5 Hz torque, held per 1 ms, crossing breakaway both ways."""
    plant = Plant(model, friction, dt, np.full(7, 1e3), reference_steps=reference_steps)
    g0 = model.gravity(np.zeros(7))
    for k in range(int(round(duration / dt))):
        t_held = np.floor(k * dt / 1e-3 + 1e-9) * 1e-3
        plant.step(g0 + 1.6 * friction.breakaway * np.sin(2 * np.pi * 1.5 * t_held
                                                           + np.arange(7)))
    return plant.q


@pytest.mark.slow
@pytest.mark.parametrize('omega_brk', [0.1, 0.01])
def test_open_loop_converges_at_first_order_to_fine_rk4(paper_model, omega_brk):
    # Open-loop stick-slip on every joint for 0.3 s against RK4 at 2 us (below the friction's
    # ~20 us time constant at omega_brk = 0.01). The implicit step is first order: halving dt
    # halves the drift, and at 1 ms it stays under 5 mrad (docs/results.md).
    friction = FrictionModel.from_peak_torque(PEAK, omega_brk)
    reference = _open_loop(paper_model, friction, 0.3, reference_steps=500)
    assert np.abs(reference).max() > 0.02                  # the joints really moved
    drift = [np.abs(_open_loop(paper_model, friction, 0.3, dt) - reference).max()
             for dt in (1e-3, 5e-4, 2.5e-4)]
    assert drift[0] < 5e-3
    assert 1.6 < drift[0] / drift[1] < 2.5 and 1.6 < drift[1] / drift[2] < 2.5, drift


@pytest.mark.slow
@pytest.mark.parametrize('omega_brk', [0.1, 0.01])
def test_closed_loop_matches_the_reference_plant(omega_brk):
    # What the results rest on: RMRCTC on the 1 ms implicit plant and on the fine RK4 plant
    # (100 steps per period) give the same motion to 3e-4 rad, and to a tenth of the tracking
    # error they measure: what the results show is the controller's error, not the
    # integrator's (docs/results.md, "Plant integrator").
    from exo_rmrctc.core.params import load_config
    from exo_rmrctc.core.run_setup import build_setup
    from exo_rmrctc.core.simulator import simulate
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous',
                                                       'friction_omega_brk': omega_brk}}))
    fast = simulate(setup, 'rmrctc', duration=1.0)
    reference = simulate(setup, 'rmrctc', duration=1.0, reference_plant_steps=100)
    difference = np.abs(fast.q - reference.q).max()
    assert difference < 3e-4
    assert difference < 0.1 * np.abs(reference.error).max()


def test_substeps_grow_when_the_friction_needs_them(paper_model):
    # A steep Stribeck drop on the light foot joints: one 1 ms implicit step would be
    # ill-posed (the objective is not convex), so the plant subdivides it.
    friction = FrictionModel.from_peak_torque(np.full(7, 30.0), 0.01)
    plant = Plant(paper_model, friction, 1e-3, np.full(7, 1e3))
    plant.step(paper_model.gravity(np.zeros(7)) + 1.0)
    assert plant.substeps > 1
    assert np.all(np.isfinite(plant.q))


def test_actuator_saturation(paper_model):
    friction = FrictionModel.from_peak_torque(PEAK, 0.1)
    plant = Plant(paper_model, friction, 1e-3, np.full(7, 2.0))
    plant.step(np.array([10.0, -10.0, 1.0, 0.0, 3.0, -3.0, 0.5]))
    np.testing.assert_array_equal(plant.applied, [2.0, -2.0, 1.0, 0.0, 2.0, -2.0, 0.5])


def test_friction_only_dissipates(paper_model):
    from exo_rmrctc.core.model.dynamics import LowerLimbModel
    model = LowerLimbModel(paper_model.subject, gravity=0.0)
    friction = FrictionModel.from_peak_torque(PEAK, 0.1)
    plant = Plant(model, friction, 1e-3, np.full(7, 1e3))
    plant.reset(np.zeros(7), np.full(7, 1.0))
    energy = [model.kinetic_energy(plant.q, plant.qd)]
    for _ in range(3000):
        plant.step(np.zeros(7))
        energy.append(model.kinetic_energy(plant.q, plant.qd))
    assert np.all(np.diff(energy) <= 1e-12)
    assert energy[-1] < 1e-6 * energy[0]       # Coulomb friction stops every joint


def test_plant_holds_still_under_gravity_compensation(paper_model):
    friction = FrictionModel.from_peak_torque(PEAK, 0.01)
    plant = Plant(paper_model, friction, 1e-3, np.full(7, 1e3))
    for _ in range(500):
        plant.step(paper_model.gravity(plant.q))
    assert np.abs(plant.q).max() < 1e-9

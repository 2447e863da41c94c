import pathlib

import numpy as np
import pytest

from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.kinematics import STOP_MARGIN_DEG
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate

CONFIG = pathlib.Path(__file__).resolve().parents[2] / 'config'

# Section 5 of the paper: max |error| per joint (deg), RMRCTC on the nominal subject.
PAPER = {'sequential': [0.38, 0.68, 0.12, 0.29, 0.19, 0.17, 0.16],
         'simultaneous': [0.38, 0.65, 0.22, 0.33, 0.13, 0.16, 0.17]}


def _setup(scenario, omega_brk=0.1, **plant):
    return build_setup(load_config(overrides={
        '/**': {'scenario': scenario, 'friction_omega_brk': omega_brk},
        'plant_simulator': plant}))


@pytest.mark.slow
@pytest.mark.parametrize('scenario', ['sequential', 'simultaneous'])
@pytest.mark.parametrize('omega_brk', [0.1, 0.01])
def test_rmrctc_meets_the_paper_on_every_joint(scenario, omega_brk):
    result = simulate(_setup(scenario, omega_brk), 'rmrctc')
    worst = np.degrees(np.abs(result.error).max(axis=0))
    assert np.all(worst <= PAPER[scenario]), worst
    assert np.abs(result.tau_friction).max() > 0.5      # the plant really has friction


def test_deterministic():
    setup = _setup('simultaneous')
    a = simulate(setup, 'rmrctc', duration=0.5)
    b = simulate(setup, 'rmrctc', duration=0.5)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau_cmd, b.tau_cmd)


def test_extrapolating_the_model_beats_holding_it():
    setup = _setup('simultaneous')
    smooth = simulate(setup, 'rmrctc', duration=2.0)
    held = simulate(setup, 'rmrctc', duration=2.0, hold_model=True)
    worst_smooth = np.abs(smooth.error).max()
    worst_held = np.abs(held.error).max()
    # holding the tick puts a sawtooth of up to qd x the model period into the error
    # (docs/results.md gives the figures)
    assert worst_held > 3 * worst_smooth, (worst_held, worst_smooth)


def test_model_rates_and_dynamics_counts():
    setup = _setup('simultaneous')
    r = simulate(setup, 'rmrctc', duration=1.0)
    m = simulate(setup, 'mrctc', duration=1.0)
    assert r.meta['dynamics_evaluations_per_sim_second'] == pytest.approx(101)
    assert m.meta['dynamics_evaluations_per_sim_second'] == pytest.approx(1001)
    # RMRCTC holds tau_M for 10 ms; MRCTC recomputes it every 1 ms
    assert np.count_nonzero(np.diff(r.tau_model[:, 1])) <= 101
    assert np.count_nonzero(np.diff(m.tau_model[:, 1])) > 900


def test_table5_gains_diverge():
    cfg = load_config(CONFIG / 'paper_table5.yaml',
                      overrides={'/**': {'scenario': 'simultaneous'}})
    result = simulate(build_setup(cfg), 'rmrctc', duration=1.0)
    assert np.degrees(np.abs(result.error).max()) > 5.0
    assert np.any(np.abs(result.tau_applied) >= 0.999 * np.array(
        cfg['plant_simulator']['effort_limit']))


@pytest.mark.parametrize('controller', ['mrctc', 'ctc'])
def test_baselines_track(controller):
    result = simulate(_setup('simultaneous'), controller, duration=2.0)
    assert np.degrees(np.abs(result.error).max()) < 1.0


def test_plant_may_differ_from_the_model():
    setup = _setup('simultaneous', plant_subject='weight_height', plant_weight_lb=200,
                   plant_height_in=75, payload_kg=2.0, friction_scale=1.5)
    assert setup.plant_model.total_mass() > setup.model.total_mass() + 2.0
    np.testing.assert_allclose(setup.plant_friction.coulomb, 1.5 * setup.friction.coulomb)
    result = simulate(setup, 'rmrctc', duration=2.0)
    # hip rotation is the joint whose gains the coupled design limits most (docs/gains.md);
    # the other joints track an order of magnitude better
    worst = np.degrees(np.abs(result.error).max(axis=0))
    assert worst.max() < 5.0
    assert np.delete(worst, 2).max() < 0.5


@pytest.mark.parametrize('files, controller, hold, scenario', [
    (['realistic.yaml'], 'rmrctc', False, 'sequential'),        # encoder, filter, delay 1
    (['realistic.yaml'], 'rmrctc-weighted', False, 'simultaneous'),
    ([], 'rmrctc', True, 'simultaneous'),                        # ideal set, held model
    (['realistic.yaml'], 'mrctc', False, 'simultaneous'),
    (['realistic.yaml'], 'rmrctc-observer', False, 'simultaneous'),
    ([], 'rmrctc-observer', False, 'sequential'),                # exact velocities
    (['paper_table5.yaml'], 'rmrctc', False, 'simultaneous'),    # diverges into the stops
])
def test_compiled_loop_equals_the_stepped_one_to_the_last_bit(files, controller, hold,
                                                             scenario):
    cfg = load_config([CONFIG / f for f in files] or None,
                      overrides={'/**': {'scenario': scenario}})
    setup = build_setup(cfg)
    fast = simulate(setup, controller, hold_model=hold, duration=1.0)
    stepped = simulate(setup, controller, hold_model=hold, duration=1.0, compiled=False)
    assert fast.meta['controller_seconds_per_sim_second'] is None
    assert stepped.meta['controller_seconds_per_sim_second'] > 0
    for field in ('q', 'qd', 'tau_cmd', 'tau_applied', 'tau_friction', 'q_model', 'qd_model',
                  'tau_model', 'qdd_model'):
        np.testing.assert_array_equal(getattr(fast, field), getattr(stepped, field),
                                      err_msg=field)
    assert fast.meta['plant_max_substeps'] == stepped.meta['plant_max_substeps']
    if files == ['paper_table5.yaml']:
        lower, upper = position_limits()
        margin = np.radians(STOP_MARGIN_DEG)
        assert np.any((fast.q < lower - margin) | (fast.q > upper + margin))  # in the stops


def _learnt_friction_scale(scale, plant):
    from exo_rmrctc.config import packaged
    setup = build_setup(load_config(packaged('realistic.yaml'), {
        '/**': {'scenario': 'simultaneous'},
        'plant_simulator': {'friction_scale': scale, 'omega_brk_scale': 1.0, **plant}}))
    return np.array(simulate(setup).meta['learnt_friction_scale']), setup


@pytest.mark.parametrize('scale', [0.5, 1.5])
def test_rmrctc_observer_learns_the_plants_friction_scale(scale):
    # the plant is the model's person and its friction torques x scale of the friction
    # model's: tau_f's learnt scale ends near it on every joint of the simultaneous scenario
    # (all joints moving, two cycles)
    learnt, setup = _learnt_friction_scale(scale, {'plant_subject': 'paper'})
    np.testing.assert_allclose(learnt, scale, atol=0.15)
    assert simulate(setup, 'rmrctc', duration=0.1).meta['learnt_friction_scale'] is None


def test_friction_learning_on_another_person_moves_each_joint_the_plants_way():
    # the realistic set's heavier, taller person: what the model misses of its inertia mixes
    # the joints' friction reversals, which all come at once in this scenario, so the light
    # joints learn up to about 0.25 more than their own friction (docs/results.md); each joint
    # still learns less than tau_f for a plant with less friction and more for one with more
    low, _ = _learnt_friction_scale(0.5, {})
    high, _ = _learnt_friction_scale(1.5, {})
    assert np.all(low < 1.0) and np.all(high > 1.0), (low, high)
    np.testing.assert_allclose(low, 0.5, atol=0.3)
    np.testing.assert_allclose(high, 1.5, atol=0.3)



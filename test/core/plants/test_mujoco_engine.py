"""The MuJoCo plant (core/plants/mujoco_engine.py) against the core: its physics is independent
(MuJoCo built from the URDF), so it checks the model, the URDF and the plant seam at once."""
import math

import mujoco
import numpy as np
import pytest

from exo_rmrctc.config import offline_files
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.kinematics import STOP_MARGIN_DEG
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.plants.builtin import STOP_PENETRATION
from exo_rmrctc.core.plants.engines import ENGINES
from exo_rmrctc.core.plants.engines import make_plant
from exo_rmrctc.core.plants.mujoco_engine import MujocoPlant
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate


@pytest.fixture(scope='module')
def realistic():
    return build_setup(load_config(offline_files('realistic'),
                                   {'plant_simulator': {'engine': 'mujoco'}}))


def _plant(setup):
    return make_plant('mujoco', setup.plant_model, setup.plant_friction, 1e-3,
                      setup.config['plant_simulator'])


def test_mass_matrix_and_bias_forces_equal_the_core_at_1000_poses(realistic):
    # the realistic plant: another subject than the table's, with a payload at the foot
    plant, model = _plant(realistic), realistic.plant_model
    m, d = plant.model, plant.data
    lower, upper = position_limits()
    rng = np.random.default_rng(7)
    full = np.zeros((7, 7))
    worst_m = worst_bias = 0.0
    for _ in range(1000):
        q, qd = rng.uniform(lower, upper), rng.uniform(-4.0, 4.0, 7)
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, full)
        core_m = model.mass_matrix(q)
        bias = model.coriolis(q, qd) + model.gravity(q)
        worst_m = max(worst_m, np.abs(full - core_m).max() / np.abs(core_m).max())
        worst_bias = max(worst_bias, np.abs(d.qfrc_bias - bias).max() / np.abs(bias).max())
    assert worst_m < 1e-8 and worst_bias < 1e-8, (worst_m, worst_bias)


def test_friction_and_actuators_are_the_plants(realistic):
    plant, friction = _plant(realistic), realistic.plant_friction
    np.testing.assert_allclose(plant.model.dof_damping, friction.viscous)
    np.testing.assert_allclose(plant.model.dof_frictionloss, friction.coulomb)
    limit = np.asarray(realistic.config['plant_simulator']['effort_limit'])
    q0 = np.zeros(7)
    plant.reset(q0)
    plant.step(np.full(7, 1e6))
    np.testing.assert_allclose(plant.applied, limit)          # saturated
    plant.reset(q0, np.full(7, 2.0))
    friction_torque = plant.step(np.zeros(7))
    # moving: the Coulomb level plus the viscous term, along the velocity
    np.testing.assert_allclose(friction_torque, friction.coulomb + 2.0 * friction.viscous,
                               rtol=1e-6)


def test_the_stops_lie_beyond_the_range_and_hold_the_actuator_at_full_torque(realistic):
    plant = _plant(realistic)
    lower, upper = position_limits()
    limit = np.asarray(realistic.config['plant_simulator']['effort_limit'])
    push = np.where(np.arange(7) % 2 == 0, 1.0, -1.0)        # each joint into one of its stops
    plant.reset(0.5 * (lower + upper))
    for _ in range(3000):
        plant.step(realistic.plant_model.gravity(plant.q) + push * limit)
    stop = np.where(push > 0, upper, lower) + push * math.radians(STOP_MARGIN_DEG)
    beyond = push * (plant.q - stop)
    assert np.all(beyond > 0) and np.all(beyond < STOP_PENETRATION), np.degrees(beyond)
    assert np.all(np.abs(plant.qd) < 1e-3)                   # at rest against the stop


@pytest.mark.parametrize('scenario', ['sequential', 'simultaneous'])
def test_the_same_run_on_both_engines_tracks_alike(scenario):
    # The engines share the rigid body to 1e-8 but not all of the friction: MuJoCo has no
    # Stribeck hump (T_brk above T_C near w_brk; core/plants/mujoco_engine.py says why), and its
    # friction loss holds any torque up to T_C at rest where Eq 41 is smooth. Near each
    # reversal the friction therefore differs by up to T_brk + T_C, for a few ms; the
    # realistic controller's observer rejects it, and the two trajectories stay close (a
    # failure prints each joint's distance). The tolerance is 0.25 deg, a fifth of the
    # smallest Section 5 figure of the paper (1.3 deg), so a wrong mass, frame or sign,
    # which moves the leg by degrees, cannot pass.
    runs = {}
    for engine in ENGINES:
        runs[engine] = simulate(build_setup(load_config(
            offline_files('realistic'), {'plant_simulator': {'engine': engine},
                                         '/**': {'scenario': scenario}})))
        assert runs[engine].meta['plant_engine'] == engine
    apart = np.degrees(np.abs(runs['builtin'].q - runs['mujoco'].q).max(axis=0))
    assert apart.max() < 0.25, dict(zip(JOINT_NAMES, apart.round(4)))
    error = np.degrees(np.abs(runs['mujoco'].q - runs['mujoco'].q_ref).max(axis=0))
    assert error.max() < 0.25, dict(zip(JOINT_NAMES, error.round(4)))


def test_the_state_is_mujocos_own_and_the_seam_names_the_engines():
    setup = build_setup()
    plant = make_plant('mujoco', setup.plant_model, setup.plant_friction, 1e-3,
                       setup.config['plant_simulator'])
    assert isinstance(plant, MujocoPlant)
    q, qd = plant.q, plant.qd
    plant.reset(np.full(7, 0.1), np.full(7, 0.2))
    plant.step(np.zeros(7))
    assert plant.q is q and plant.qd is qd                   # the loops hold these arrays
    assert plant.statistics()['plant_engine'] == 'mujoco'
    with pytest.raises(ValueError, match=r"engine must be one of \['builtin', 'mujoco'\] "
                                         r"\(engine: 'ode'\)"):
        make_plant('ode', setup.plant_model, setup.plant_friction, 1e-3,
                   setup.config['plant_simulator'])

"""The still of the layout (analysis/still.py): the leg posed by the URDF's kinematics, and
one PNG of a bag."""
import numpy as np

from exo_rmrctc.analysis.still import link_origins
from exo_rmrctc.analysis.still import still
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.run_setup import plant_description
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.run_bag import write_run


def test_the_leg_hangs_at_the_zero_pose_and_swings_forward_with_hip_flexion():
    setup = build_setup(load_config())
    urdf = plant_description(setup)
    names = list(setup.config['/**']['joints'])
    hanging, _ = link_origins(urdf, names, np.zeros(7))
    flexed, segments = link_origins(urdf, names, np.radians([0, 60, 0, 0, 0, 0, 0]))
    lowest = min(hanging, key=lambda link: hanging[link][2])
    # hanging, the foot is a leg's length below the hip; flexed 60 deg, it rises
    assert hanging[lowest][2] < -0.5
    assert flexed[lowest][2] > hanging[lowest][2] + 0.2
    assert len(segments) >= 7


def test_a_still_of_a_bag_is_one_png(tmp_path):
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    bag = tmp_path / 'run.mcap'
    write_run(simulate(setup, duration=0.3), bag, robot_description=plant_description(setup))
    out = still(bag, tmp_path / 'still.png', at_s=0.1)
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and out.stat().st_size > 20000


def test_every_plot_of_the_layout_resolves_on_a_bags_run(tmp_path):
    from exo_rmrctc.analysis.still import SCRIPT_FIELDS
    from exo_rmrctc.analysis.still import series
    from exo_rmrctc.io.layout import foxglove_layout
    from exo_rmrctc.io.layout import JOINT_FIELDS
    from exo_rmrctc.io.run_reader import read_run
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    bag = tmp_path / 'run.mcap'
    write_run(simulate(setup, duration=0.3), bag)
    result = read_run(bag)
    assert set(SCRIPT_FIELDS) == set(JOINT_FIELDS)
    for panel in foxglove_layout()['configById'].values():
        for path in panel.get('paths', []):
            if path['value'].startswith('/exo/estop') or path['value'].startswith(
                    '/exo/heartbeat'):
                continue                    # a state panel, not drawn
            values = series(result, path['value'])
            assert values.shape == result.t.shape and np.isfinite(values[:-1]).all(), path
    # a script field is the named joint's column, in degrees; a contract row its field's
    knee = list(result.joint_names).index('knee_flexion')
    np.testing.assert_array_equal(series(result, '/studio_script/joints.knee_flexion.error_deg'),
                                  np.degrees(result.q_model - result.q)[:, knee])
    np.testing.assert_array_equal(series(result, '/effort_controller/commands.data[3]'),
                                  result.tau_cmd[:, 3])
    np.testing.assert_array_equal(series(result, '/exo/plant/friction_torque.data[4]'),
                                  result.tau_friction[:, 3])

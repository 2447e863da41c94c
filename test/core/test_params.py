import pathlib

import pytest
import yaml

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.params import NODES

CONFIG = pathlib.Path(__file__).resolve().parents[2] / 'config'


def test_default_yaml_equals_the_tables():
    shipped = load_config(CONFIG / 'default.yaml')
    defaults = load_config()
    for section in ['/**', *NODES]:
        assert shipped[section] == defaults[section], section


def test_every_shipped_config_loads():
    # ros2_controllers.yaml is a controller_manager's and ros2_control_example.yaml the urdf
    # command's (test/core/model/test_ros2_control.py), canopen.yaml the CANopen driver's bus
    # and drives (test/canopen/test_config.py)
    for path in CONFIG.glob('*.yaml'):
        if path.name not in ('ros2_controllers.yaml', 'ros2_control_example.yaml',
                             'canopen.yaml'):
            load_config(path)


def _write(tmp_path, doc):
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize('section, name, value, message', [
    ('joint_controller', 'kp', [1.0] * 6, 'must have 7 values'),
    ('joint_controller', 'kv', [1.0] * 6 + [float('nan')], 'element 6'),
    ('joint_controller', 'ki', [1.0] * 6 + [-1.0], 'element 6'),
    ('/**', 'model_rate_ratio', 2.5, 'integer'),
    ('/**', 'scenario', 'zigzag', 'must be one of'),
    ('plant_simulator', 'payload_kg', 'heavy', 'must be a number'),
    ('/**', 'base_period_s', 0.0, 'must be finite and in'),
])
def test_bad_values_name_the_parameter(tmp_path, section, name, value, message):
    path = _write(tmp_path, {section: {'ros__parameters': {name: value}}})
    with pytest.raises(ValueError) as err:
        load_config(path)
    assert f'parameter {name}' in str(err.value) and message in str(err.value)


def test_unknown_names_are_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown parameter 'kpp'"):
        load_config(_write(tmp_path, {'joint_controller': {'ros__parameters': {'kpp': 1}}}))
    with pytest.raises(ValueError, match="unknown section 'jont_controller'"):
        load_config(_write(tmp_path, {'jont_controller': {'ros__parameters': {}}}))


def test_shared_values_reach_every_node():
    cfg = load_config(overrides={'/**': {'friction_omega_brk': 0.01}})
    for node in NODES:
        assert cfg[node]['friction_omega_brk'] == 0.01

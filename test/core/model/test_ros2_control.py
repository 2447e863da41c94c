"""The ros2_control contract: the URDF's <ros2_control> block and <dynamics>, and
config/ros2_controllers.yaml, against the message contract (io/topics.py), the configuration
and ros2_control's URDF parser; the block's options and their YAML file."""
import dataclasses
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from exo_rmrctc.cli import main
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.urdf import ACTUATOR_ROLE
from exo_rmrctc.core.model.urdf import JOINT_ROLE
from exo_rmrctc.core.model.urdf import MOCK_HARDWARE
from exo_rmrctc.core.model.urdf import ros2_control_from
from exo_rmrctc.core.model.urdf import Ros2Control
from exo_rmrctc.core.model.urdf import TRANSMISSION_PLUGIN
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.run_setup import plant_description
from exo_rmrctc.io import topics

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'


@pytest.fixture(scope='module')
def setup():
    return build_setup(load_config(overrides={'plant_simulator': {'friction_scale': 1.5}}))


def test_the_ros2_control_block_declares_the_leg_as_the_configuration_has_it(setup):
    robot = ET.fromstring(plant_description(setup))
    (block,) = robot.findall('ros2_control')
    assert block.get('type') == 'system'
    assert block.find('hardware/plugin').text == MOCK_HARDWARE
    config = setup.config
    joints = block.findall('joint')
    assert [j.get('name') for j in joints] == list(config['/**']['joints'])
    for joint, limit in zip(joints, config['plant_simulator']['effort_limit']):
        (command,) = joint.findall('command_interface')
        assert command.get('name') == 'effort'
        bounds = {p.get('name'): float(p.text) for p in command.findall('param')}
        assert bounds == {'min': -limit, 'max': limit}
        assert [s.get('name') for s in joint.findall('state_interface')] == [
            'position', 'velocity', 'effort']


def test_each_joint_has_the_plants_friction_as_its_dynamics(setup):
    robot = ET.fromstring(plant_description(setup))
    dynamics = {j.get('name'): j.find('dynamics') for j in robot.findall('joint')
                if j.get('type') == 'revolute'}
    assert list(dynamics) == list(setup.config['/**']['joints'])
    np.testing.assert_allclose([float(d.get('damping')) for d in dynamics.values()],
                               setup.plant_friction.viscous, rtol=1e-11)
    np.testing.assert_allclose([float(d.get('friction')) for d in dynamics.values()],
                               setup.plant_friction.coulomb, rtol=1e-11)


def test_the_controllers_file_gives_the_graphs_topics_rate_and_joints():
    doc = yaml.safe_load((CONFIG / 'ros2_controllers.yaml').read_text())
    config = load_config()
    manager = doc['controller_manager']['ros__parameters']
    rate = 1.0 / config['/**']['base_period_s']
    assert manager['update_rate'] == rate
    types = {name: manager[name]['type'] for name in ('joint_state_broadcaster',
                                                      'effort_controller')}
    assert types == {'joint_state_broadcaster': 'joint_state_broadcaster/JointStateBroadcaster',
                     'effort_controller': 'effort_controllers/JointGroupEffortController'}
    # the liveness both ways: the controller's count into the driver's GPIO command
    # interface, the driver's count of measurements out as a joint position
    assert manager['liveness_controller']['type'] == \
        'forward_command_controller/ForwardCommandController'
    assert '/liveness_controller/commands' == topics.LIVENESS
    assert doc['liveness_controller']['ros__parameters'] == {
        'joints': ['controller_liveness'], 'interface_name': 'count'}
    driver = doc['driver_liveness_broadcaster']['ros__parameters']
    assert manager['driver_liveness_broadcaster']['type'] == types['joint_state_broadcaster']
    assert driver['use_local_topics'] and driver['joints'] == [topics.DRIVER_NAME]
    assert driver['map_interface_to_joint_state'] == {'position': driver['interfaces'][0]}
    assert '/driver_liveness_broadcaster/joint_states' == topics.DRIVER_LIVENESS
    broadcaster = doc['joint_state_broadcaster']['ros__parameters']
    assert broadcaster['update_rate'] == rate
    assert broadcaster['frame_id'] == topics.STATE_FRAME
    # a JointGroupEffortController takes ~/commands, joint_state_broadcaster publishes
    # /joint_states (its node's namespace, the root here)
    (effort,) = [name for name, kind in types.items() if kind.endswith('EffortController')]
    assert f'/{effort}/commands' == topics.COMMANDS
    assert topics.JOINT_STATES == '/joint_states'
    assert doc['effort_controller']['ros__parameters']['joints'] == list(config['/**']['joints'])


def test_urdf_command_takes_the_hardware_plugin():
    out = subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'urdf', '--hardware-plugin',
                          'topic_based_ros2_control/TopicBasedSystem'],
                         capture_output=True, text=True, check=True).stdout
    robot = ET.fromstring(out)
    assert robot.find('ros2_control/hardware/plugin').text == \
        'topic_based_ros2_control/TopicBasedSystem'
    assert all(j.find('dynamics') is not None for j in robot.findall('joint')
               if j.get('type') == 'revolute')


def _effort_limits(max_effort, lower, upper, q, qd):
    """ros-controls/ros2_control (jazzy), joint_limits/src/joint_limits_helpers.cpp,
    compute_effort_limits: at or beyond a position limit and moving on outwards (or at
    rest), the outward effort limit is 0."""
    low, high = -max_effort, max_effort
    if q <= lower and qd <= 0.0:
        low = 0.0
    elif q >= upper and qd >= 0.0:
        high = 0.0
    return low, high


def test_command_limits_stay_off_because_the_limiter_would_cut_the_knee_at_its_start_pose():
    # enforce_command_limits is set on purpose: the driver's ActuatorGuard applies the effort
    # limits and fades outward torque near the stops; ros2_control's limiter would zero any
    # positive knee torque at the standing pose, which is the knee's upper limit (0)
    doc = yaml.safe_load((CONFIG / 'ros2_controllers.yaml').read_text())
    assert doc['controller_manager']['ros__parameters']['enforce_command_limits'] is False
    config = load_config()
    setup = build_setup(config)
    q0 = setup.trajectory.sample_at(0.0)[0]
    lower, upper = position_limits()
    cut = [name for j, name in enumerate(config['/**']['joints'])
           if 0.0 in _effort_limits(config['plant_simulator']['effort_limit'][j], lower[j],
                                    upper[j], q0[j], 0.0)]
    assert cut == ['knee_flexion'], cut


# parse_resource_from_xml: any other child of <ros2_control> is "invalid tag name"
_BLOCK_CHILDREN = ('hardware', 'properties', 'joint', 'sensor', 'gpio', 'transmission')


def _attribute(element, name):
    """get_attribute_value: a missing attribute throws "no attribute '<name>' in '<tag>' tag"."""
    value = element.get(name)
    assert value is not None, f"no attribute '{name}' in '{element.tag}' tag"
    return value.strip()


def _text(element):
    """get_text_for_element: the stripped text; none is "text not specified" and ''."""
    return (element.text or '').strip()


def _params(element):
    """parse_parameters_from_xml: each <param> needs a name ("no parameter name attribute set
    in param tag"); its text is the value."""
    return {_attribute(p, 'name'): _text(p) for p in element.findall('param')}


def _interfaces(component, tag):
    """parse_interfaces_from_xml: a name, then min, max and initial_value among its params;
    data_type double unless given, and Handle parses a double's initial_value with stod
    (hardware_interface/include/hardware_interface/handle.hpp)."""
    out = {}
    for interface in component.findall(tag):
        params = out[_attribute(interface, 'name')] = _params(interface)
        assert interface.get('data_type', 'double') == 'double'
        if 'initial_value' in params:
            float(params['initial_value'])
    return out


def _reduction(element):
    """get_parameter_value_or(element->FirstChildElement(), "mechanical_reduction", 1.0): a
    child's text, or 1.0 silently where there is none or it is no number: so it must be one."""
    reductions = [_text(c) for c in element.findall('mechanical_reduction')]
    assert len(reductions) == 1, f'{element.get("name")}: mechanical_reduction read as 1.0'
    return float(reductions[0])


def parse_like_ros2_control(urdf):
    """The <ros2_control> blocks of a URDF as ros2_control reads them, each as
    {name, type, plugin, hardware_params, joints, gpios, transmissions}; AssertionError with
    the parser's complaint where it would throw or silently read something else.

    Follows ros-controls/ros2_control (jazzy), hardware_interface/src/component_parser.cpp:
    parse_control_resources_from_urdf (a <robot> root, at least one <ros2_control>; every
    joint of a block present in the URDF and not fixed), parse_resource_from_xml (the name
    and type attributes, <hardware> with a <plugin>, only its known children),
    parse_component_from_xml and parse_complex_component_from_xml (a joint's and a gpio's
    name and interfaces), parse_interfaces_from_xml, parse_parameters_from_xml,
    parse_transmission_from_xml (a name and a <plugin>), parse_transmission_joint_from_xml
    and parse_transmission_actuator_from_xml (name and role each; mechanical_reduction by
    get_parameter_value_or), auto_fill_transmission_interfaces (a transmission's joints are
    joints of its block); transmission_interface's src/simple_transmission_loader.cpp (load:
    the reduction of the first joint) and include/transmission_interface/
    simple_transmission.hpp (the constructor: not 0; configure: a joint and an actuator).
    """
    robot = ET.fromstring(urdf)
    assert robot.tag == 'robot', 'the robot tag is not root element in URDF'
    blocks = robot.findall('ros2_control')
    assert blocks, "no 'ros2_control' tag found in the URDF"
    urdf_joints = {j.get('name'): j.get('type') for j in robot.findall('joint')}
    out = []
    for block in blocks:
        info = {'name': _attribute(block, 'name'), 'type': _attribute(block, 'type'),
                'joints': {}, 'gpios': {}, 'transmissions': {}}
        for child in block:
            assert child.tag in _BLOCK_CHILDREN, f"invalid tag name '{child.tag}'"
        (hardware,) = block.findall('hardware')
        plugin = hardware.find('plugin')
        assert plugin is not None, 'Missing <plugin> tag of <hardware> element'
        info['plugin'], info['hardware_params'] = _text(plugin), _params(hardware)
        for tag, kind in (('joint', 'joints'), ('gpio', 'gpios')):
            for component in block.findall(tag):
                info[kind][_attribute(component, 'name')] = {
                    'command': _interfaces(component, 'command_interface'),
                    'state': _interfaces(component, 'state_interface'),
                    'params': _params(component)}
        for transmission in block.findall('transmission'):
            name = _attribute(transmission, 'name')
            plugin = transmission.find('plugin')
            assert plugin is not None, f'Missing <plugin> tag of <transmission> for {name}'
            joints = [(_attribute(j, 'name'), _attribute(j, 'role'), _reduction(j))
                      for j in transmission.findall('joint')]
            actuators = [(_attribute(a, 'name'), _attribute(a, 'role'))
                         for a in transmission.findall('actuator')]
            for joint, _role, _ in joints:
                assert joint in info['joints'], (
                    f"Transmission '{name}' declared joint '{joint}' is not available")
            if _text(plugin) == TRANSMISSION_PLUGIN:
                assert joints and actuators, f'{name}: no joint or actuator handles'
                assert joints[0][2] != 0.0, 'Transmission reduction ratio cannot be zero.'
            info['transmissions'][name] = {'plugin': _text(plugin), 'joints': joints,
                                           'actuators': actuators}
        for joint in info['joints']:
            assert joint in urdf_joints, f"Joint '{joint}' not found in URDF"
            assert urdf_joints[joint] != 'fixed', f"Joint '{joint}' is of type 'fixed'"
        out.append(info)
    return out


# every part of the block at once, the prefix too
FULL = Ros2Control(
    hardware_plugin='my_exo_driver/ExoSystem',
    hardware_params={'can_interface': 'can0', 'label': 'a <b> & "c"'},
    joint_params={'knee_flexion': {'node_id': '4'}, 'hip_flexion': {'node_id': '2'}},
    gear_ratios={'knee_flexion': 120.0, 'ankle_dorsiflexion': 80.5},
    initial_state={'knee_flexion': {'position': -0.25, 'velocity': 0.0}},
    initial_command={'hip_flexion': {'effort': 0.0}}, prefix='left_')


@pytest.mark.parametrize('spec', [Ros2Control(), FULL,
                                  Ros2Control(liveness_gpio=False, prefix='right_')],
                         ids=['defaults', 'everything', 'no_gpio'])
def test_the_block_is_what_ros2_controls_parser_reads(paper_model, spec):
    (info,) = parse_like_ros2_control(paper_model.to_urdf(ros2_control=spec))
    p = spec.prefix
    assert (info['type'], info['plugin']) == ('system', spec.hardware_plugin)
    assert info['hardware_params'] == spec.hardware_params
    assert list(info['joints']) == [p + name for name in JOINT_NAMES]
    for name in JOINT_NAMES:
        joint = info['joints'][p + name]
        assert joint['params'] == spec.joint_params.get(name, {})
        initial = {kind: {interface: float(params['initial_value'])
                          for interface, params in joint[kind].items()
                          if 'initial_value' in params} for kind in ('state', 'command')}
        assert initial == {'state': spec.initial_state.get(name, {}),
                           'command': spec.initial_command.get(name, {})}
        assert set(joint['command']['effort']) >= {'min', 'max'}
    transmissions = {joints[0][0]: (t['plugin'], joints, t['actuators'])
                     for t in info['transmissions'].values() for joints in [t['joints']]}
    assert transmissions == {
        p + name: (TRANSMISSION_PLUGIN, [(p + name, JOINT_ROLE, ratio)],
                   [(f'{p}{name}_motor', ACTUATOR_ROLE)])
        for name, ratio in spec.gear_ratios.items()}
    assert bool(info['gpios']) == spec.liveness_gpio


@pytest.mark.parametrize('old, new, complaint', [
    ('<mechanical_reduction>120</mechanical_reduction>', '', 'read as 1.0'),
    ('>120</mechanical_reduction>', '>1:120</mechanical_reduction>', 'could not convert'),
    ('<joint name="left_knee_flexion" role="joint1">', '<joint name="left_knee" role="joint1">',
     'is not available'),
    ('<actuator name="left_knee_flexion_motor" role="actuator1"/>', '', 'no joint or actuator'),
    ('role="joint1"', '', "no attribute 'role'"),
    ('<plugin>transmission_interface/SimpleTransmission</plugin>', '', 'Missing <plugin>'),
    ('<joint name="left_hip_flexion">', '<joint name="left_base_to_pelvis">', "type 'fixed'"),
    ('<gpio name="exo_driver">', '<gpio>', "no attribute 'name'"),
    ('<param name="node_id">', '<param>', "no attribute 'name'")])
def test_the_parser_check_refuses_what_ros2_control_would(paper_model, old, new, complaint):
    # one mutation at a time of a block the check passes: it is not vacuous
    urdf = paper_model.to_urdf(ros2_control=FULL)
    assert old in urdf
    with pytest.raises((AssertionError, ValueError), match=complaint):
        parse_like_ros2_control(urdf.replace(old, new, 1))


def test_the_liveness_gpios_are_those_the_controllers_file_and_the_contract_name(paper_model):
    """docs/hardware.md, Liveness: the driver's GPIO command interface controller_liveness/count
    (what liveness_controller forwards into) and state interface exo_driver/measurements (what
    driver_liveness_broadcaster publishes)."""
    (info,) = parse_like_ros2_control(paper_model.to_urdf())
    doc = yaml.safe_load((CONFIG / 'ros2_controllers.yaml').read_text())
    forward = doc['liveness_controller']['ros__parameters']
    broadcaster = doc['driver_liveness_broadcaster']['ros__parameters']
    assert broadcaster['joints'] == [topics.DRIVER_NAME]
    assert info['gpios'] == {
        forward['joints'][0]: {'command': {forward['interface_name']: {}}, 'state': {},
                               'params': {}},
        topics.DRIVER_NAME: {'command': {}, 'state': {broadcaster['interfaces'][0]: {}},
                             'params': {}}}


def test_the_example_file_is_what_the_block_declares(paper_model):
    spec = ros2_control_from(CONFIG / 'ros2_control_example.yaml')
    doc = yaml.safe_load((CONFIG / 'ros2_control_example.yaml').read_text())
    assert spec.hardware_plugin == doc['hardware_plugin'] != MOCK_HARDWARE
    assert spec.gear_ratios == {name: float(r) for name, r in doc['gear_ratios'].items()}
    (info,) = parse_like_ros2_control(paper_model.to_urdf(ros2_control=spec))
    assert info['hardware_params'] == {k: str(v) for k, v in doc['hardware_params'].items()}
    assert {name: joint['params'] for name, joint in info['joints'].items()} == {
        name: {k: str(v) for k, v in params.items()}
        for name, params in doc['joint_params'].items()}
    assert len(info['transmissions']) == 7 and len(info['gpios']) == 2


def _urdf(argv, capsys):
    assert main(['urdf', '--paper', *argv]) == 0
    return capsys.readouterr().out


def test_the_options_and_a_yaml_file_of_the_same_write_the_same_urdf(tmp_path, capsys):
    """The round trip: FULL as options, and as the YAML file that holds the same."""
    options = ['--hardware-plugin', FULL.hardware_plugin, '--prefix', FULL.prefix]
    for option, values in (('--hardware-param', FULL.hardware_params),
                           ('--gear-ratio', FULL.gear_ratios)):
        options += [a for k, v in values.items() for a in (option, f'{k}={v}')]
    for option, values in (('--joint-param', FULL.joint_params), ('--initial-state',
                           FULL.initial_state), ('--initial-command', FULL.initial_command)):
        options += [a for j, inner in values.items() for k, v in inner.items()
                    for a in (option, f'{j}/{k}={v}')]
    path = tmp_path / 'leg.yaml'
    path.write_text(yaml.safe_dump(dataclasses.asdict(FULL)))
    assert ros2_control_from(path) == FULL
    from_options = _urdf(options, capsys)
    assert _urdf(['--ros2-control', str(path)], capsys) == from_options
    (info,) = parse_like_ros2_control(from_options)
    assert info['hardware_params'] == FULL.hardware_params
    assert {t['joints'][0][0]: t['joints'][0][2] for t in info['transmissions'].values()} == {
        FULL.prefix + name: ratio for name, ratio in FULL.gear_ratios.items()}


def test_the_options_win_over_the_file_entry_by_entry(tmp_path, capsys):
    path = tmp_path / 'leg.yaml'
    path.write_text(yaml.safe_dump({
        'hardware_plugin': 'my_exo_driver/ExoSystem', 'prefix': 'left_',
        'gear_ratios': {'knee_flexion': 100, 'hip_flexion': 50},
        'joint_params': {'knee_flexion': {'node_id': 4, 'bus': 'can0'}}}))
    out = _urdf(['--ros2-control', str(path), '--gear-ratio', 'knee_flexion=120',
                 '--joint-param', 'knee_flexion/bus=can1', '--prefix', 'right_',
                 '--no-liveness-gpio'], capsys)
    (info,) = parse_like_ros2_control(out)
    assert info['plugin'] == 'my_exo_driver/ExoSystem' and not info['gpios']
    assert {t['joints'][0][0]: t['joints'][0][2] for t in info['transmissions'].values()} == {
        'right_knee_flexion': 120.0, 'right_hip_flexion': 50.0}
    assert info['joints']['right_knee_flexion']['params'] == {'node_id': '4', 'bus': 'can1'}


@pytest.mark.parametrize('argv, doc, message', [
    (['--gear-ratio', 'knee_flexion=-3'], None,
     '--gear-ratio must be a number > 0 (--gear-ratio: knee_flexion=-3)'),
    (['--gear-ratio', 'knee_flexion'], None,
     '--gear-ratio must be JOINT=RATIO (--gear-ratio: knee_flexion)'),
    (['--joint-param', 'knee/node_id=4'], None, '--joint-param must name a joint of the leg'),
    (['--initial-state', 'knee_flexion/torque=1'], None,
     '--initial-state must name an interface of the joint, position, velocity, effort'),
    (['--initial-command', 'knee_flexion/effort=inf'], None,
     '--initial-command must be a finite number'),
    (['--prefix', 'left/'], None, '--prefix must be empty or a name'),
    (['--hardware-param', 'a b=1'], None, '--hardware-param must be a name'),
    ([], '- a\n- b\n', 'the file must be a mapping of hardware_plugin'),
    ([], 'gear_ratio: {knee_flexion: 100}\n', 'each key must be one of'),
    ([], 'gear_ratios: {knee: 100}\n', 'gear_ratios must name a joint of the leg'),
    ([], 'gear_ratios: {knee_flexion: 0}\n',
     'gear_ratios.knee_flexion must be a number > 0 (gear_ratios.knee_flexion: 0)'),
    ([], 'joint_params: {knee_flexion: 4}\n', 'joint_params.knee_flexion must be a mapping'),
    ([], 'hardware_params: {a: [1, 2]}\n', 'hardware_params.a must be a text or a number'),
    ([], 'prefix: 3\n', 'prefix must be empty or a name'),
    ([], 'liveness_gpio: maybe\n', 'liveness_gpio must be true or false'),
    ([], 'hardware_plugin: mock\n', 'hardware_plugin must be a plugin class name'),
    ([], 'gear_ratios: {knee_flexion: [1\n', 'not valid YAML')])
def test_bad_input_is_one_error_naming_the_field(tmp_path, capsys, argv, doc, message):
    if doc is not None:
        path = tmp_path / 'leg.yaml'
        path.write_text(doc)
        argv = [*argv, '--ros2-control', str(path)]
    assert main(['urdf', '--paper', '-o', str(tmp_path / 'leg.urdf'), *argv]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith('error: ') and message in line, line
    assert not (tmp_path / 'leg.urdf').exists()

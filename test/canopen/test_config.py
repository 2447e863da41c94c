"""The driver's configuration (canopen/config.py): the shipped file loads, and every bad
configuration is one clear error naming the field, before any bus is opened."""
import pathlib

import pytest
import yaml

from exo_rmrctc.canopen import config
from exo_rmrctc.core.model.kinematics import JOINT_NAMES

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHIPPED = ROOT / 'config' / 'canopen.yaml'


def _write(tmp_path, change=None, eds_text=None):
    doc = yaml.safe_load(SHIPPED.read_text())
    body = doc['canopen_driver']['ros__parameters']
    eds = tmp_path / 'exo_drive.eds'
    eds.write_text(eds_text if eds_text is not None
                   else (ROOT / 'config' / 'exo_drive.eds').read_text())
    if change:
        change(body)
    path = tmp_path / 'canopen.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def test_the_shipped_file_loads_at_500_hz_on_two_buses():
    loaded = config.load(SHIPPED, JOINT_NAMES, 500.0)
    assert [b.name for b in loaded.buses] == ['leg_a', 'leg_b']
    assert [j.name for j in loaded.joints] == list(JOINT_NAMES)
    assert [p.label for p in loaded.pdos] == ['rpdo1', 'tpdo1', 'tpdo2']
    loads = loaded.loads(500.0)
    assert max(load.load for load in loads.values()) < loaded['max_bus_load']
    # the udp_multicast bus stays on this host: interface-local group, hop limit 0
    kwargs = loaded.buses[0].can_kwargs()
    assert kwargs['channel'].startswith('ff11:') and kwargs['hop_limit'] == 0


def test_1_khz_is_refused_naming_the_bus_and_the_rate_that_fits():
    with pytest.raises(ValueError, match=r'bus leg_a: load must be <= 70 % .* at most \d+ Hz'):
        config.load(SHIPPED, JOINT_NAMES, 1000.0)


def _one_bus(body):
    body['buses'] = ['leg_a']
    for joint in JOINT_NAMES:
        body[joint]['bus'] = 'leg_a'
    del body['leg_b']


@pytest.mark.parametrize('change, match', [
    (lambda b: b['knee_flexion'].update(node_id=5), 'node_id must be unique on bus leg_b '
     r'\(node_id: 5, of knee_flexion and knee_rotation\)'),
    (lambda b: b['knee_flexion'].update(node_id=200),
     r'node_id.*must be finite and in \[1, 127\]'),
    (lambda b: b['knee_flexion'].update(bus='leg_c'), r"bus must be one of \['leg_a', 'leg_b'\]"),
    (lambda b: b['knee_flexion'].update(direction=0), 'direction must be 1 or -1'),
    (lambda b: b['knee_flexion'].update(gear_ratio=-3.0), 'gear_ratio'),
    (lambda b: b.pop('ankle_pronation'), 'every joint of the graph needs a section'),
    (lambda b: b['knee_flexion'].update(gearratio=3.0), "unknown parameter 'gearratio'"),
    (lambda b: b.update(tpdo1=['statusword', 'torque_actual', 'position_actual',
                              'velocity_actual'], tpdo2=[]),
     'tpdo1 must map at most 8 bytes on a classic CAN bus'),
    (lambda b: b.update(tpdo2=[]), 'velocity_actual must be mapped in a tpdo'),
    (lambda b: b.update(tpdo2=['velocity_actual', 'statusword']),
     'an object must be mapped once'),
    (lambda b: b.update(heartbeat_consumer_ms=100),
     'heartbeat_consumer_ms must be > heartbeat_ms'),
    (_one_bus, r'bus leg_a: load must be <= 70 %'),
])
def test_a_bad_configuration_is_one_clear_error(tmp_path, change, match):
    with pytest.raises(ValueError, match=match):
        config.load(_write(tmp_path, change), JOINT_NAMES, 500.0)


def test_an_eds_without_the_cia_402_objects_is_refused(tmp_path):
    text = (ROOT / 'config' / 'exo_drive.eds').read_text()
    start = text.index('[6071]')
    without = text[:start] + text[text.index('[6072]'):]
    with pytest.raises(ValueError, match=r'eds must hold the CiA 402 objects .* lacks 0x6071 '
                       'target torque'):
        config.load(_write(tmp_path, eds_text=without), JOINT_NAMES, 500.0)


def test_a_file_that_is_not_an_eds_is_refused(tmp_path):
    with pytest.raises(ValueError, match='eds must be a readable EDS or DCF file'):
        config.load(_write(tmp_path, eds_text='[6071\nnot an eds'), JOINT_NAMES, 500.0)

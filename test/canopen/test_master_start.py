"""The master's start against emulated drives on python-can's in-process virtual bus: a drive
that is not there, one that is not a CiA 402 drive, and one whose rated torque is not the
configuration's are each one error naming the drive, before anything moves."""
import pathlib
import struct
import uuid

import pytest
import yaml

from exo_rmrctc.canopen import config
from exo_rmrctc.canopen.emulated import EmulatedDrive
from exo_rmrctc.canopen.master import Master
from exo_rmrctc.core.model.kinematics import JOINT_NAMES

canopen = pytest.importorskip('canopen')
ROOT = pathlib.Path(__file__).resolve().parents[2]
EFFORT_LIMIT = [60.0] * len(JOINT_NAMES)


@pytest.fixture
def bench(tmp_path):
    """(the configuration, the master's networks, the drives by joint): every bus a virtual
    channel of its own, the master's side and the drives' side on it."""
    doc = yaml.safe_load((ROOT / 'config' / 'canopen.yaml').read_text())
    body = doc['canopen_driver']['ros__parameters']
    body['boot_timeout_s'] = 0.3
    for joint in JOINT_NAMES:
        body[joint]['eds'] = str(ROOT / 'config' / 'exo_drive.eds')
    path = tmp_path / 'canopen.yaml'
    path.write_text(yaml.safe_dump(doc))
    loaded = config.load(path, JOINT_NAMES, 500.0)
    masters, sides, drives = {}, {}, {}
    for bus in loaded.buses:
        channel = f'{bus.name}-{uuid.uuid4()}'
        for nets in (masters, sides):
            nets[bus.name] = canopen.Network()
            nets[bus.name].connect(interface='virtual', channel=channel)
    for joint in loaded.joints:
        drives[joint.name] = EmulatedDrive(joint, sides[joint.bus])
    yield loaded, masters, drives
    for network in list(masters.values()) + list(sides.values()):
        network.disconnect()


def _start(loaded, masters):
    master = Master(loaded, 500.0, networks=masters)
    master.start(EFFORT_LIMIT)
    return master


def test_drives_that_answer_as_configured_are_started(bench):
    loaded, masters, drives = bench
    master = _start(loaded, masters)
    assert [link.joint.name for link in master.links] == list(JOINT_NAMES)
    # each drive's own limit (0x6072): the effort limit in per mille of its rated torque
    for link in master.links:
        got = int.from_bytes(drives[link.joint.name].node.get_data(0x6072, 0), 'little')
        assert got == abs(link.joint.units.torque_to_per_mille(EFFORT_LIMIT[0])) + 1


def test_a_drive_that_is_not_on_its_bus_is_named(bench):
    loaded, masters, drives = bench
    # node 4's SDO server hears nothing: no drive answers at that id
    drives['knee_flexion'].network.unsubscribe(0x600 + 4)
    with pytest.raises(ValueError, match=r'node_id must be a drive on its bus: node 4 \(joint '
                                         r'knee_flexion, bus leg_b\) did not answer an SDO '
                                         r'read of 0x1000 within 0.3 s'):
        _start(loaded, masters)


def test_a_drive_of_another_profile_is_refused(bench):
    loaded, masters, drives = bench
    drives['hip_rotation'].node.data_store[0x1000] = {0: struct.pack('<I', 0x00000191)}
    with pytest.raises(ValueError, match=r'drive hip_rotation \(node 3, bus leg_a\) must be a '
                                         r'CiA 402 drive \(device type 0x1000: profile 401\)'):
        _start(loaded, masters)


def test_a_rated_torque_that_is_not_the_drives_is_refused(bench):
    loaded, masters, drives = bench
    drives['ankle_pronation'].node.data_store[0x6076] = {0: struct.pack('<I', 800)}
    with pytest.raises(ValueError, match=r"rated_torque_mnm must be the drive's 0x6076 "
                                         r'\(rated_torque_mnm: \d+, drive ankle_pronation '
                                         r'\(node 7, bus leg_b\): 800\)'):
        _start(loaded, masters)

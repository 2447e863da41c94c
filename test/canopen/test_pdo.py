"""PDO mappings (canopen/pdo.py): sizes, COB-IDs, the layout both sides use."""
import pytest

from exo_rmrctc.canopen.pdo import PdoMap


def test_a_mapping_packs_and_unpacks_its_objects():
    tpdo1 = PdoMap.of_names('tpdo1', ['statusword', 'torque_actual', 'position_actual'])
    assert tpdo1.size == 8 and tpdo1.cob_id(4) == 0x184
    values = {'statusword': 0x0237, 'torque_actual': -1234, 'position_actual': -2 ** 31}
    data = tpdo1.pack(values)
    assert len(data) == 8 and data[:2] == b'\x37\x02'               # little-endian
    assert tpdo1.unpack(data) == values
    with pytest.raises(ValueError, match='tpdo1 data must be 8 bytes'):
        tpdo1.unpack(data[:6])


def test_the_drive_reads_the_same_layout_from_its_mapping_entries():
    rpdo1 = PdoMap.of_names('rpdo1', ['controlword', 'target_torque'])
    assert [e.value for e in rpdo1.entries] == [0x60400010, 0x60710010]
    again = PdoMap.from_entries('rx', 1, [e.value for e in rpdo1.entries])
    assert again == rpdo1 and again.cob_id(7) == 0x207
    with pytest.raises(ValueError, match='entry: 0x60710020'):
        PdoMap.from_entries('rx', 1, [0x60710020])                   # 32 bits of an INTEGER16


def test_a_mapping_over_a_frame_is_refused():
    big = PdoMap.of_names('tpdo1', ['statusword', 'torque_actual', 'position_actual',
                                    'velocity_actual'])
    with pytest.raises(ValueError, match=r'tpdo1 must map at most 8 bytes on a classic CAN bus '
                       r'\(tpdo1: 12 bytes'):
        big.check_size()
    big.check_size(fd=True)


@pytest.mark.parametrize('label, names, match', [
    ('tpdo9', ['statusword'], 'PDO must be'), ('xpdo1', ['statusword'], 'PDO must be named'),
    ('rpdo1', ['speed'], "rpdo1 must map objects of .*'speed'"), ('rpdo1', [], 'at least one')])
def test_bad_mappings_name_the_field(label, names, match):
    with pytest.raises(ValueError, match=match):
        PdoMap.of_names(label, names)

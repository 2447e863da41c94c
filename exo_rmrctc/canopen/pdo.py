"""PDO mappings (CiA 301, 'PDO mapping'): which CiA 402 objects each PDO carries, its size,
its COB-ID and its byte layout.

A mapping entry is the UNSIGNED32 of 0x16xx / 0x1Axx: index << 16 | subindex << 8 | bits.
The driver writes the mapping into each drive by SDO at start (canopen's PdoMap.save, the
standard's procedure); a drive packs and unpacks its PDOs by the mapping it was given, so the
emulator builds its layout from its own object dictionary's entries (from_entries), not
from this module's names.
"""
from dataclasses import dataclass
import struct

__all__ = ['OBJECTS', 'Entry', 'PdoMap', 'CLASSIC_MAX_BYTES', 'FD_MAX_BYTES', 'COB_BASE',
           'REQUIRED_RX', 'REQUIRED_TX', 'SYNC_COB_ID', 'heartbeat_cob_id', 'emcy_cob_id']

CLASSIC_MAX_BYTES = 8
FD_MAX_BYTES = 64
SYNC_COB_ID = 0x080
# CiA 301's predefined connection set: the first four RPDOs and TPDOs of a node
COB_BASE = {('rx', 1): 0x200, ('rx', 2): 0x300, ('rx', 3): 0x400, ('rx', 4): 0x500,
            ('tx', 1): 0x180, ('tx', 2): 0x280, ('tx', 3): 0x380, ('tx', 4): 0x480}
# the communication and mapping parameter records of PDO number 1 (the n-th is + n - 1)
COMMUNICATION = {'rx': 0x1400, 'tx': 0x1800}
MAPPING = {'rx': 0x1600, 'tx': 0x1A00}


@dataclass(frozen=True)
class Entry:
    """One mapped object: its name here, index, subindex, size (bits) and signedness."""

    name: str
    index: int
    subindex: int
    bits: int
    signed: bool

    @property
    def value(self):
        """The mapping entry as written into 0x16xx / 0x1Axx."""
        return self.index << 16 | self.subindex << 8 | self.bits

    @property
    def code(self):
        """Its struct format character (little-endian fields, CiA 301)."""
        return {(8, False): 'B', (8, True): 'b', (16, False): 'H', (16, True): 'h',
                (32, False): 'I', (32, True): 'i'}[(self.bits, self.signed)]


# the CiA 402 objects the cyclic exchange uses (IEC 61800-7-201 data types)
OBJECTS = {e.name: e for e in (
    Entry('controlword', 0x6040, 0, 16, False),
    Entry('statusword', 0x6041, 0, 16, False),
    Entry('modes_of_operation', 0x6060, 0, 8, True),
    Entry('target_torque', 0x6071, 0, 16, True),
    Entry('torque_actual', 0x6077, 0, 16, True),
    Entry('position_actual', 0x6064, 0, 32, True),
    Entry('velocity_actual', 0x606C, 0, 32, True),
)}
_BY_INDEX = {(e.index, e.subindex): e for e in OBJECTS.values()}
# what the cyclic exchange needs in each direction, whatever the split over PDOs
REQUIRED_RX = ('controlword', 'target_torque')
REQUIRED_TX = ('statusword', 'torque_actual', 'position_actual', 'velocity_actual')


def heartbeat_cob_id(node_id):
    return 0x700 + node_id


def emcy_cob_id(node_id):
    return 0x080 + node_id


@dataclass(frozen=True)
class PdoMap:
    """One PDO: direction ('rx': master to drive, an RPDO of the drive; 'tx': a TPDO),
    number (1 to 4) and its entries, in order."""

    direction: str
    number: int
    entries: tuple

    def __post_init__(self):
        if (self.direction, self.number) not in COB_BASE:
            raise ValueError(f'PDO must be rpdo1..4 or tpdo1..4 (PDO: {self.label})')
        if not self.entries:
            raise ValueError(f'{self.label} must map at least one object ({self.label}: [])')
        object.__setattr__(self, '_struct', struct.Struct(
            '<' + ''.join(e.code for e in self.entries)))

    @classmethod
    def of_names(cls, label, names):
        """The PDO labelled 'rpdoN' / 'tpdoN' mapping the named OBJECTS."""
        direction = {'rpdo': 'rx', 'tpdo': 'tx'}.get(label[:4])
        if direction is None or not label[4:].isdigit():
            raise ValueError(f'PDO must be named rpdo1..4 or tpdo1..4 (PDO: {label!r})')
        unknown = [n for n in names if n not in OBJECTS]
        if unknown:
            raise ValueError(f'{label} must map objects of {sorted(OBJECTS)} '
                             f'({label}: {unknown[0]!r})')
        return cls(direction, int(label[4:]), tuple(OBJECTS[n] for n in names))

    @classmethod
    def from_entries(cls, direction, number, values):
        """The PDO a drive's mapping record holds: its UNSIGNED32 entries (0x16xx:1.. or
        0x1Axx:1..); ValueError for an object this exchange does not know."""
        entries = []
        for value in values:
            key, bits = (value >> 16, (value >> 8) & 0xFF), value & 0xFF
            entry = _BY_INDEX.get(key)
            if entry is None or entry.bits != bits:
                raise ValueError(f'a mapping entry must be one of the cyclic objects '
                                 f'(entry: 0x{value:08X})')
            entries.append(entry)
        return cls(direction, number, tuple(entries))

    @property
    def label(self):
        return f'{"rpdo" if self.direction == "rx" else "tpdo"}{self.number}'

    @property
    def names(self):
        return tuple(e.name for e in self.entries)

    @property
    def size(self):
        """Bytes of data."""
        return sum(e.bits for e in self.entries) // 8

    @property
    def communication_index(self):
        return COMMUNICATION[self.direction] + self.number - 1

    @property
    def mapping_index(self):
        return MAPPING[self.direction] + self.number - 1

    def cob_id(self, node_id):
        return COB_BASE[(self.direction, self.number)] + node_id

    def check_size(self, fd=False):
        """ValueError when the mapping does not fit a frame (8 bytes; CAN FD: 64)."""
        limit = FD_MAX_BYTES if fd else CLASSIC_MAX_BYTES
        if self.size > limit:
            raise ValueError(f'{self.label} must map at most {limit} bytes on a '
                             f'{"CAN FD" if fd else "classic CAN"} bus ({self.label}: '
                             f'{self.size} bytes: {", ".join(self.names)})')

    def pack(self, values):
        """Frame data from {name: integer} (every entry's)."""
        return self._struct.pack(*(values[e.name] for e in self.entries))

    def unpack(self, data):
        """{name: integer} from frame data; ValueError for data of another length."""
        if len(data) != self._struct.size:
            raise ValueError(f'{self.label} data must be {self._struct.size} bytes '
                             f'({self.label}: {len(data)} bytes)')
        return dict(zip(self.names, self._struct.unpack(data)))

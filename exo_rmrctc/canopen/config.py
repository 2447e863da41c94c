"""The CANopen driver's configuration: its tables, its loader and every check that can be made
before a drive is touched.

The file is ROS 2 parameter YAML with one section, `canopen_driver`: the bus-wide parameters
(BUS_WIDE), one map per bus named in `buses` (BUS), and one map per joint (JOINT), keyed by
the joint's name. Paths (the EDS files) are relative to the file. load() validates every
value against its row (core/params.validate, as the graph's parameters are), then the whole:
unique node ids per bus, each joint's bus known, every PDO within a frame and the required
objects mapped, every EDS carrying the CiA 402 objects and the PDO records the mapping
uses, and every bus's load under max_bus_load at the graph's rate.
"""
from dataclasses import dataclass
import pathlib

import yaml

from exo_rmrctc.canopen import pdo
from exo_rmrctc.canopen.busload import bus_load
from exo_rmrctc.canopen.units import JointUnits
from exo_rmrctc.canopen.units import VELOCITY_UNITS
from exo_rmrctc.core.param_spec import Param
from exo_rmrctc.core.params import validate

__all__ = ['BUS_WIDE', 'BUS', 'JOINT', 'SECTION', 'Bus', 'Joint', 'CanopenConfig', 'load',
           'check_eds', 'REQUIRED_OBJECTS', 'PDO_LABELS']

SECTION = 'canopen_driver'
PDO_LABELS = ('rpdo1', 'rpdo2', 'tpdo1', 'tpdo2', 'tpdo3')
BUS_WIDE = (
    Param('buses', 'str[]', ['leg'], 'the buses, each a section of its own (BUS)'),
    Param('max_bus_load', 'float', 0.7, 'the worst-case load a bus may carry (busload.py): '
          'the rest is for EMCY, SDO and the arbitration of late frames', lo=0.05, hi=0.95),
    Param('heartbeat_ms', 'int', 50, "each drive's heartbeat producer time (0x1017)", lo=1,
          hi=10000, unit='ms'),
    Param('heartbeat_consumer_ms', 'int', 150, "the driver's consumer time of each drive's "
          'heartbeat: no heartbeat for this long means the drive is lost', lo=2, hi=60000,
          unit='ms'),
    Param('master_node_id', 'int', 100, "the driver's own node id: the COB-ID of its "
          'heartbeat (0x700 + id)', lo=1, hi=127),
    Param('master_heartbeat_ms', 'int', 50, "the driver's heartbeat producer time, which the "
          "drives' own watchdog consumes (0: none)", lo=0, hi=10000, unit='ms'),
    Param('drive_consumer_ms', 'int', 150, "the drives' consumer time of the driver's "
          'heartbeat (0x1016): the drive faults on its own when the driver goes silent (0: '
          'not watched)', lo=0, hi=60000, unit='ms'),
    Param('sdo_timeout_s', 'float', 0.5, 'the SDO timeout of the configuration at start',
          lo=0.01, hi=30, unit='s'),
    Param('boot_timeout_s', 'float', 5.0, "how long the driver waits for every drive's "
          'first heartbeat at start', lo=0.1, hi=600, unit='s'),
    Param('rpdo1', 'str[]', ['controlword', 'target_torque'], 'objects of RPDO 1'),
    Param('rpdo2', 'str[]', [], 'objects of RPDO 2 (empty: not used)'),
    Param('tpdo1', 'str[]', ['statusword', 'torque_actual', 'position_actual'],
          'objects of TPDO 1'),
    Param('tpdo2', 'str[]', ['velocity_actual'], 'objects of TPDO 2 (empty: not used)'),
    Param('tpdo3', 'str[]', [], 'objects of TPDO 3 (empty: not used)'),
)
BUS = (
    Param('interface', 'str', 'udp_multicast', "python-can's interface: socketcan on the "
          'exoskeleton, udp_multicast for the emulator on one host'),
    Param('channel', 'str', 'ff11::4578:6f31', "python-can's channel: can0 for socketcan; a "
          'multicast group for udp_multicast (ff11::/16: interface-local, never on a wire)'),
    Param('port', 'int', 43113, 'udp_multicast only: its UDP port', lo=1, hi=65535),
    Param('bitrate', 'int', 1000000, 'the nominal bit rate (socketcan: as `ip link` set it)',
          lo=10000, hi=1000000, unit='bit/s'),
    Param('data_bitrate', 'int', 0, 'CAN FD data phase bit rate (0: classic CAN)', lo=0,
          hi=8000000, unit='bit/s'),
)
JOINT = (
    Param('bus', 'str', 'leg', 'the bus the drive is on'),
    Param('node_id', 'int', 1, 'its CANopen node id', lo=1, hi=127),
    Param('eds', 'str', 'exo_drive.eds', 'its EDS or DCF file (relative to this file)'),
    Param('gear_ratio', 'float', 100.0, 'motor turns per joint turn', lo=1e-3, hi=1e5),
    Param('increments_per_rev', 'int', 4096, 'encoder increments per motor turn', lo=1,
          hi=2 ** 31 - 1),
    Param('rated_torque_mnm', 'int', 500, "the motor's rated torque (0x6076)", lo=1,
          hi=2 ** 32 - 1, unit='mN m'),
    Param('torque_constant', 'float', 0.07, "the motor's torque constant", lo=1e-6, hi=100,
          unit='N m/A'),
    Param('direction', 'int', 1, '+1: a positive motor turn is a positive joint angle; -1 the '
          'other way', lo=-1, hi=1),
    Param('zero_offset', 'int', 0, 'position actual value (0x6064) at the joint zero',
          lo=-2 ** 31, hi=2 ** 31 - 1, unit='increments'),
    Param('velocity_unit', 'str', 'increments_per_s', 'the unit of velocity actual (0x606C)',
          choices=VELOCITY_UNITS),
)
# what an EDS must hold for this driver (CiA 301 and CiA 402 objects)
REQUIRED_OBJECTS = {
    0x1000: 'device type', 0x1016: 'consumer heartbeat time', 0x1017: 'producer heartbeat time',
    0x6040: 'controlword', 0x6041: 'statusword', 0x6060: 'modes of operation',
    0x6061: 'modes of operation display', 0x6064: 'position actual value',
    0x606C: 'velocity actual value', 0x6071: 'target torque', 0x6072: 'max torque',
    0x6076: 'motor rated torque', 0x6077: 'torque actual value',
}


@dataclass(frozen=True)
class Bus:
    name: str
    interface: str
    channel: str
    port: int
    bitrate: int
    data_bitrate: int

    def can_kwargs(self):
        """python-can's Bus(...) arguments for this bus."""
        if self.interface == 'udp_multicast':
            # hop limit 0: the frames are looped back to this host's sockets and go no further
            return {'interface': self.interface, 'channel': self.channel, 'port': self.port,
                    'hop_limit': 0, 'fd': bool(self.data_bitrate)}
        return {'interface': self.interface, 'channel': self.channel, 'bitrate': self.bitrate,
                **({'fd': True, 'data_bitrate': self.data_bitrate} if self.data_bitrate else {})}


@dataclass(frozen=True)
class Joint:
    name: str
    bus: str
    node_id: int
    eds: pathlib.Path
    units: JointUnits


@dataclass(frozen=True)
class CanopenConfig:
    """The validated configuration. joints in the graph's order; pdos: the PdoMaps used."""

    source: str
    values: dict
    buses: tuple
    joints: tuple
    pdos: tuple

    def __getitem__(self, name):
        return self.values[name]

    def joints_on(self, bus):
        return tuple(j for j in self.joints if j.bus == bus)

    @property
    def rx(self):
        return tuple(p for p in self.pdos if p.direction == 'rx')

    @property
    def tx(self):
        return tuple(p for p in self.pdos if p.direction == 'tx')

    def loads(self, rate_hz):
        """{bus name: BusLoad} at the cycle rate rate_hz."""
        sizes = [(p.label, p.size) for p in self.pdos]
        master = self['master_heartbeat_ms'] * 1e-3
        return {b.name: bus_load(b.name, b.bitrate, rate_hz, len(self.joints_on(b.name)), sizes,
                                 self['heartbeat_ms'] * 1e-3, master, b.data_bitrate)
                for b in self.buses}


def _section(table, raw, where):
    if not isinstance(raw, dict):
        raise ValueError(f'{where} must be a map ({where}: {raw!r})')
    known = {p.name for p in table}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f'{where}: unknown parameter {unknown[0]!r} (known: {sorted(known)})')
    out = {}
    for param in table:
        try:
            out[param.name] = validate(param, raw.get(param.name, param.default))
        except ValueError as exc:
            raise ValueError(f'{where}: {exc}') from None
    return out


def load(path, joints, rate_hz, check_files=True):
    """The CanopenConfig of a file for the graph's joints (names, in order) at the cycle rate
    rate_hz (Hz: the graph's base rate). ValueError naming the field and the value for
    anything wrong. check_files: also read every EDS (check_eds)."""
    path = pathlib.Path(path)
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f'{path}: cannot be read as YAML ({exc})') from None
    body = doc.get(SECTION) if isinstance(doc, dict) else None
    raw = (body or {}).get('ros__parameters') if isinstance(body, dict) else None
    if not isinstance(raw, dict):
        raise ValueError(f'{path}: needs a {SECTION}: ros__parameters: map')
    raw = dict(raw)
    names = [p.name for p in BUS_WIDE]
    bus_names = raw.get('buses', ['leg'])
    nested = {k: raw.pop(k) for k in list(raw) if k not in names}
    values = _section(BUS_WIDE, raw, f'{path} [{SECTION}]')
    unknown = sorted(set(nested) - set(values['buses']) - set(joints))
    if unknown:
        raise ValueError(f'{path}: {unknown[0]!r} must be a bus of buses or a joint of the '
                         f'graph ({unknown[0]}: not among {list(bus_names)} + {list(joints)})')
    buses = tuple(Bus(name, **_section(BUS, nested.get(name, {}), f'{path} [{name}]'))
                  for name in values['buses'])
    parsed = []
    for name in joints:
        if name not in nested:
            raise ValueError(f'{path}: every joint of the graph needs a section (joint: {name})')
        one = _section(JOINT, nested[name], f'{path} [{name}]')
        if one['direction'] not in (1, -1):
            raise ValueError(f'{path} [{name}]: direction must be 1 or -1 (direction: '
                             f'{one["direction"]})')
        if one['bus'] not in values['buses']:
            raise ValueError(f'{path} [{name}]: bus must be one of {values["buses"]} '
                             f'(bus: {one["bus"]!r})')
        units = JointUnits(one['gear_ratio'], one['increments_per_rev'],
                           one['rated_torque_mnm'], one['torque_constant'], one['direction'],
                           one['zero_offset'], one['velocity_unit'])
        parsed.append(Joint(name, one['bus'], one['node_id'], path.parent / one['eds'], units))
    seen = {}
    for joint in parsed:
        key = (joint.bus, joint.node_id)
        if key in seen:
            raise ValueError(f'{path}: node_id must be unique on bus {joint.bus} (node_id: '
                             f'{joint.node_id}, of {seen[key]} and {joint.name})')
        seen[key] = joint.name
        if joint.node_id == values['master_node_id']:
            raise ValueError(f"{path} [{joint.name}]: node_id must not be the master's "
                             f'(node_id: {joint.node_id})')
    pdos = tuple(pdo.PdoMap.of_names(label, values[label]) for label in PDO_LABELS
                 if values[label])
    config = CanopenConfig(str(path), values, buses, tuple(parsed), pdos)
    _check_pdos(config)
    if values['heartbeat_consumer_ms'] <= values['heartbeat_ms']:
        raise ValueError(f'{path}: heartbeat_consumer_ms must be > heartbeat_ms '
                         f'(heartbeat_consumer_ms: {values["heartbeat_consumer_ms"]}, '
                         f'heartbeat_ms: {values["heartbeat_ms"]})')
    consumer = values['drive_consumer_ms']
    if consumer and consumer <= values['master_heartbeat_ms']:
        raise ValueError(f'{path}: drive_consumer_ms must be > master_heartbeat_ms '
                         f'(drive_consumer_ms: {values["drive_consumer_ms"]})')
    for load_ in config.loads(rate_hz).values():
        load_.check(values['max_bus_load'])
    if check_files:
        for joint in parsed:
            check_eds(joint.eds, config.pdos, joint.name)
    return config


def _check_pdos(config):
    for direction, required in (('rx', pdo.REQUIRED_RX), ('tx', pdo.REQUIRED_TX)):
        mapped = [n for p in config.pdos if p.direction == direction for n in p.names]
        for name in required:
            if name not in mapped:
                raise ValueError(f'{config.source}: {name} must be mapped in a '
                                 f'{"r" if direction == "rx" else "t"}pdo (mapped: {mapped})')
        twice = sorted({n for n in mapped if mapped.count(n) > 1})
        if twice:
            raise ValueError(f'{config.source}: an object must be mapped once ({twice[0]}: '
                             f'{mapped.count(twice[0])} times)')
    for bus in config.buses:
        for p in config.pdos:
            p.check_size(fd=bool(bus.data_bitrate))


def check_eds(path, pdos, joint=''):
    """ValueError unless the EDS/DCF at path reads and holds REQUIRED_OBJECTS and the
    communication and mapping records of every PDO of pdos."""
    from canopen import objectdictionary
    where = f'{path}' + (f' (joint {joint})' if joint else '')
    try:
        od = objectdictionary.import_od(str(path))
    except Exception as exc:      # noqa: BLE001 - any parse error of a user's file
        raise ValueError(f'eds must be a readable EDS or DCF file (eds: {where}: '
                         f'{type(exc).__name__}: {exc})') from None
    need = dict(REQUIRED_OBJECTS)
    for p in pdos:
        need[p.communication_index] = f'{p.label} communication parameter'
        need[p.mapping_index] = f'{p.label} mapping parameter'
    missing = [f'0x{index:04X} {what}' for index, what in sorted(need.items())
               if index not in od]
    if missing:
        raise ValueError(f'eds must hold the CiA 402 objects this driver uses (eds: {where} '
                         f'lacks {", ".join(missing)})')

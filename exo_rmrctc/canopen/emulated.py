"""One emulated CiA 402 drive on python-canopen's LocalNode: the EDS's object dictionary, its
SDO server and NMT slave with heartbeat (canopen's own), and this package's state machine
(cia402.Drive), PDOs and EMCY.

As a drive does, it packs its TPDOs and unpacks its RPDOs by the mapping the master wrote
into its object dictionary (read back when NMT starts it), applies a synchronous RPDO at the
next SYNC (CiA 301: transmission type 1), and watches the master's heartbeat when 0x1016
names it (its own watchdog: a fault, EMCY 0x8130, when the master goes silent). Faults are
injected by its owner (fault(code, register)); silence (set_silent) stops everything it
sends and hears, as a drive whose transceiver died. Every time is the caller's (monotonic s).
"""
import struct
import time

from exo_rmrctc.canopen import cia402
from exo_rmrctc.canopen import pdo
from exo_rmrctc.canopen.emcy import HEARTBEAT_ERROR

__all__ = ['EmulatedDrive', 'REGISTER']

# the error register (0x1001) set with each fault's code: generic, and its class
REGISTER = {0x2: 0x03, 0x8: 0x11}


def _read_u32(node, index, subindex):
    return int.from_bytes(node.get_data(index, subindex), 'little')


class EmulatedDrive:
    """The drive of one joint (canopen.config.Joint) on `network` (canopen.Network)."""

    def __init__(self, joint, network):
        import canopen
        self.joint = joint
        self.node = canopen.LocalNode(joint.node_id, str(joint.eds))
        self.node.data_store.setdefault(0x6076, {})[0] = struct.pack(
            '<I', joint.units.rated_torque_mnm)
        self.node.add_write_callback(self._on_write)
        network.add_node(self.node)
        self.network = network
        self.machine = cia402.Drive()
        self.rx = {}                 # COB-ID -> PdoMap, as mapped by the master
        self.tx = []
        self.operational = False
        self.pending = {'controlword': 0, 'target_torque': 0}
        self.target = 0              # per mille, latched at the last SYNC
        self.silent = False
        self.fault_present_until = 0.0
        self.master_heard = None     # s of the master's last heartbeat
        self.master_id = 0
        self.consumer_s = 0.0
        self.last_fault = None
        for cob_base in range(0x200, 0x600, 0x100):
            network.subscribe(cob_base + joint.node_id, self._on_rpdo)

    def boot(self):
        """Power-up: the boot-up message, then pre-operational (CiA 301)."""
        self.node.nmt.state = 'RESET'
        self.node.nmt.state = 'PRE-OPERATIONAL'

    def _on_write(self, index, subindex, od, data):
        if index == 0x1016 and subindex == 1:
            value = int.from_bytes(data, 'little')
            self.master_id, self.consumer_s = (value >> 16) & 0x7F, (value & 0xFFFF) * 1e-3
            self.network.subscribe(pdo.heartbeat_cob_id(self.master_id), self._on_master)
        if index == 0x6040:
            self.pending['controlword'] = int.from_bytes(data, 'little')

    def _on_master(self, _cob_id, _data, _timestamp):
        # (the frame's own stamp is the interface's clock, not the watchdog's monotonic one)
        if not self.silent:
            self.master_heard = time.monotonic()

    def _on_rpdo(self, cob_id, data, _timestamp):
        mapping = self.rx.get(cob_id)
        if mapping is None or self.silent or not self.operational:
            return
        try:
            self.pending.update(mapping.unpack(data))
        except ValueError:
            pass                           # a frame of another length: a drive ignores it

    def _read_mappings(self):
        """The PDOs the master configured, from this drive's own object dictionary."""
        self.rx, self.tx = {}, []
        for direction, count in (('rx', 4), ('tx', 4)):
            for number in range(1, count + 1):
                comm = pdo.COMMUNICATION[direction] + number - 1
                mapping_index = pdo.MAPPING[direction] + number - 1
                if comm not in self.node.object_dictionary:
                    continue
                cob_id = _read_u32(self.node, comm, 1)
                entries = self.node.get_data(mapping_index, 0)[0]
                if cob_id & 0x80000000 or not entries:
                    continue
                values = [_read_u32(self.node, mapping_index, i + 1) for i in range(entries)]
                mapping = pdo.PdoMap.from_entries(direction, number, values)
                if direction == 'rx':
                    self.rx[cob_id & 0x7FF] = mapping
                else:
                    self.tx.append((cob_id & 0x7FF, mapping))

    def on_sync(self, now, fault_present=False):
        """At a SYNC: apply the RPDOs received since the last one (the controlword to the
        state machine; the target torque latched), check the master's heartbeat. Returns
        whether the drive takes part (operational and not silent)."""
        operational = self.node.nmt.state == 'OPERATIONAL'
        if operational and not self.operational:
            self._read_mappings()
        self.operational = operational
        if self.silent or not operational:
            return False
        present = fault_present or now < self.fault_present_until
        self.machine.on_controlword(self.pending['controlword'], present)
        self.target = self.pending['target_torque'] if self.machine.torque_enabled else 0
        return True

    def watch(self, now):
        """The drive's own watchdog on the master's heartbeat (0x1016); True when it fires
        (a silent drive hears no heartbeat either, so it fires there too)."""
        if (self.consumer_s and self.master_heard is not None
                and now - self.master_heard > self.consumer_s
                and self.machine.state is not cia402.State.FAULT):
            self.fault(HEARTBEAT_ERROR, now)
            return True
        return False

    def transmit(self, values):
        """Send the TPDOs of the sampled values ({name: integer} of the cyclic objects)."""
        values = dict(values, statusword=self.machine.statusword())
        for cob_id, mapping in self.tx:
            self.network.send_message(cob_id, mapping.pack(values))

    def fault(self, code, now, lasting_s=0.0):
        """A fault of EMCY `code`: the state machine to fault, the EMCY sent (unless silent:
        then when it speaks again); a reset is refused for lasting_s."""
        self.machine.fault()
        self.fault_present_until = now + lasting_s
        register = REGISTER.get(code >> 12, 0x01)
        self.node.data_store.setdefault(0x1001, {})[0] = bytes([register])
        self.node.data_store.setdefault(0x603F, {})[0] = struct.pack('<H', code)
        self.last_fault = (code, register)
        if not self.silent:
            self.node.emcy.send(code, register)

    def set_silent(self, silent, heartbeat_ms):
        """Stop (True) or resume everything this drive sends and hears."""
        self.silent = silent
        if silent:
            self.node.nmt.stop_heartbeat()
            return
        self.master_heard = None
        self.node.nmt.start_heartbeat(heartbeat_ms)
        if self.last_fault is not None and self.machine.state is cia402.State.FAULT:
            self.node.emcy.send(*self.last_fault)

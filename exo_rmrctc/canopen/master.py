"""The cyclic CiA 402 master of the leg's drives, over python-canopen, without ROS.

start() connects every bus (python-can, whatever interface the configuration names), and
configures each drive by SDO before anything moves: its device type must be CiA 402's, its
rated torque (0x6076) the configuration's, then the heartbeat producer (0x1017) and the
consumer of the master's heartbeat (0x1016, the drive's own watchdog), the mode (0x6060:
cyclic synchronous torque), the max torque (0x6072) and the PDOs (canopen's PdoMap.save, the
CiA 301 procedure), then NMT start. A drive that does not answer is an error naming its joint,
node id and bus.

exchange(tau, target) is one cycle, for the caller's thread: each drive's RPDOs (its
controlword from the state machine towards target, its target torque), one SYNC per bus, then
the TPDOs the drives answer with, waited for up to WAIT_FRACTION of a period. The TPDOs,
heartbeats and EMCY messages arrive in canopen's receiving threads; their callbacks only
store what came.

health(now) says which drives are lost (no heartbeat for heartbeat_consumer_ms), in fault
(statusword) or have sent an EMCY: any of it latches `faulted`, and the caller applies the
safe torque to every joint until reset() finds every drive back and answering.
"""
import collections
import threading
import time

import numpy as np

from exo_rmrctc.canopen import cia402
from exo_rmrctc.canopen import pdo
from exo_rmrctc.canopen.emcy import describe_emcy

__all__ = ['Master', 'DriveLink', 'CIA402_PROFILE']

CIA402_PROFILE = 402        # 0x1000's low 16 bits for a drive of CiA 402
EMCY_KEPT = 100
# of a period, the longest the cycle waits for the drives' TPDOs: at the shipped rate and
# bitrate, the TPDOs of a bus's drives take about half the period on the wire alone (the
# arithmetic of canopen/busload.py), and the rest of the period is the publishing and the
# next RPDOs'
WAIT_FRACTION = 0.5


class DriveLink:
    """What the master knows of one drive: its joint, its canopen RemoteNode, its last
    readings (the raw integers of the TPDOs) and its health."""

    def __init__(self, joint, node, tx):
        self.joint = joint
        self.node = node
        self.tx = tx
        self.values = {'statusword': 0, 'torque_actual': 0, 'position_actual': 0,
                       'velocity_actual': 0}
        self.state = None
        self.controlword = 0
        self.heard_s = None            # monotonic s of the last heartbeat
        self.nmt = None
        self.lost = False
        self.frames = 0

    @property
    def where(self):
        j = self.joint
        return f'{j.name} (node {j.node_id}, bus {j.bus})'


class Master:
    """The drives of `config` (canopen.config.CanopenConfig) cycled at rate_hz.

    clock : monotonic s (the heartbeat consumer's clock). networks : {bus name:
    canopen.Network} already made (tests); default: one per bus from its python-can
    arguments."""

    def __init__(self, config, rate_hz, networks=None, clock=time.monotonic):
        self.config = config
        self.period = 1.0 / rate_hz
        self.clock = clock
        self.networks = dict(networks or {})
        self.links = []
        self.faulted = False
        self.why = ''                   # the latched fault's line
        self.faults = 0
        self.emcys = collections.deque(maxlen=EMCY_KEPT)   # (s, joint, code, register, text)
        self._new_emcy = collections.deque(maxlen=EMCY_KEPT)
        self._lock = threading.Lock()
        self._due = 0
        self._arrived = threading.Event()
        self.incomplete = 0             # cycles whose TPDOs did not all arrive in time
        self.cycles = 0
        self._reset_asked = False
        self.heartbeat = None

    # -- start ---------------------------------------------------------------------------

    def start(self, effort_limit):
        """Connect, configure every drive (its 0x6072 to the joint's effort_limit, (n,) N m),
        start them (NMT); ValueError naming the drive and what is wrong."""
        import can
        import canopen
        for bus in self.config.buses:
            if bus.name not in self.networks:
                network = canopen.Network()
                network.connect(**bus.can_kwargs())
                self.networks[bus.name] = network
        for joint in self.config.joints:
            node = self.networks[joint.bus].add_node(joint.node_id, str(joint.eds))
            node.sdo.RESPONSE_TIMEOUT = self.config['sdo_timeout_s']
            link = DriveLink(joint, node, self.config.tx)
            self.links.append(link)
            node.nmt.add_heartbeat_callback(lambda state, link=link: self._on_heartbeat(link,
                                                                                        state))
            node.emcy.add_callback(lambda entry, link=link: self._on_emcy(link, entry))
        for link, limit in zip(self.links, effort_limit):
            self._answers(link)
            try:
                self._configure(link, limit)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError,
                    can.CanError) as exc:
                raise ValueError(f'drive {link.where} must accept its configuration by SDO '
                                 f'({type(exc).__name__}: {exc})') from None
        master_s = self.config['master_heartbeat_ms'] * 1e-3
        if master_s:
            node_id = self.config['master_node_id']
            self.heartbeat = [n.send_periodic(pdo.heartbeat_cob_id(node_id), [0x05], master_s)
                              for n in self.networks.values()]
        for network in self.networks.values():
            network.nmt.state = 'OPERATIONAL'         # broadcast: every node of the bus

    def _answers(self, link):
        """Wait up to boot_timeout_s for the drive to answer an SDO read of its device type
        (0x1000); ValueError naming it when it does not, or is not a CiA 402 drive."""
        import canopen
        deadline = self.clock() + self.config['boot_timeout_s']
        while True:
            try:
                device = link.node.sdo.upload(0x1000, 0)
                break
            except canopen.SdoCommunicationError:
                if self.clock() >= deadline:
                    raise ValueError(
                        f'node_id must be a drive on its bus: node {link.joint.node_id} (joint '
                        f'{link.joint.name}, bus {link.joint.bus}) did not answer an SDO read '
                        f'of 0x1000 within {self.config["boot_timeout_s"]:g} s (is the node id '
                        'right, the drive powered and on this bus?)') from None
        profile = int.from_bytes(device, 'little') & 0xFFFF
        if profile != CIA402_PROFILE:
            raise ValueError(f'drive {link.where} must be a CiA 402 drive (device type '
                             f'0x1000: profile {profile})')

    def _configure(self, link, effort_limit):
        joint, sdo = link.joint, link.node.sdo
        rated = sdo[0x6076].raw
        if rated != joint.units.rated_torque_mnm:
            raise ValueError(f"rated_torque_mnm must be the drive's 0x6076 (rated_torque_mnm: "
                             f'{joint.units.rated_torque_mnm}, drive {link.where}: {rated})')
        # the drive's own torque limit: the joint's effort limit, in per mille of rated
        sdo[0x6072].raw = min(abs(joint.units.torque_to_per_mille(effort_limit)) + 1, 0xFFFF)
        sdo[0x1017].raw = self.config['heartbeat_ms']
        link.heard_s = self.clock()                    # the consumer's time starts here
        consumer = self.config['drive_consumer_ms']
        if self.config['master_heartbeat_ms'] and consumer:
            sdo[0x1016][1].raw = self.config['master_node_id'] << 16 | consumer
        sdo[0x6060].raw = cia402.CST_MODE
        sdo[0x6040].raw = cia402.Command.DISABLE_VOLTAGE.value
        node = link.node
        for mapping in self.config.pdos:
            one = (node.rpdo if mapping.direction == 'rx' else node.tpdo)[mapping.number]
            one.clear()
            for entry in mapping.entries:
                one.add_variable(entry.index, entry.subindex)
            one.cob_id = mapping.cob_id(joint.node_id)
            one.trans_type = 1                         # synchronous, every SYNC
            one.enabled = True
            one.save()
            if mapping.direction == 'tx':
                # the cyclic path decodes with its own layout (pdo.PdoMap), in the receiving
                # thread, without canopen's per-variable decoding
                node.network.unsubscribe(one.cob_id, one.on_message)
                node.network.subscribe(one.cob_id, lambda _id, data, _t, m=mapping,
                                       link=link: self._on_tpdo(link, m, data))

    # -- receiving threads ---------------------------------------------------------------

    def _on_tpdo(self, link, mapping, data):
        try:
            link.values.update(mapping.unpack(data))
        except ValueError:
            return                                      # a foreign frame: not ours to count
        link.frames += 1
        with self._lock:
            self._due -= 1
            if self._due == 0:
                self._arrived.set()

    def _on_heartbeat(self, link, state):
        link.heard_s = self.clock()
        link.nmt = state

    def _on_emcy(self, link, entry):
        self._new_emcy.append((self.clock(), link, entry.code, entry.register))

    # -- the cycle -----------------------------------------------------------------------

    def exchange(self, tau, target):
        """One cycle: RPDOs with tau ((n,) N m; applied by drives in operation enabled),
        each drive's controlword towards target (cia402.Target), a SYNC on each bus, then the
        TPDOs, waited for up to WAIT_FRACTION of a period. Returns whether they all
        arrived."""
        rx = self.config.rx
        expected = 0
        for j, link in enumerate(self.links):
            if link.lost:
                continue
            state = link.state or cia402.State.SWITCH_ON_DISABLED
            reset = self._reset_asked
            link.controlword = cia402.next_controlword(state, target, reset, link.controlword)
            enabled = state is cia402.State.OPERATION_ENABLED
            values = {'controlword': link.controlword, 'modes_of_operation': cia402.CST_MODE,
                      'target_torque': link.joint.units.torque_to_per_mille(tau[j])
                      if enabled else 0}
            network = link.node.network
            for mapping in rx:
                network.send_message(mapping.cob_id(link.joint.node_id), mapping.pack(values))
            expected += len(link.tx)
        with self._lock:
            self._due = expected
            self._arrived.clear()
        for network in self.networks.values():
            network.send_message(pdo.SYNC_COB_ID, b'')
        complete = expected == 0 or self._arrived.wait(WAIT_FRACTION * self.period)
        self.cycles += 1
        if not complete:
            self.incomplete += 1
        for link in self.links:
            try:
                link.state = cia402.state_of(link.values['statusword'])
            except ValueError:
                link.state = None
        return complete

    def readings(self):
        """(q, qd, tau) of the last TPDOs, (n,) rad, rad/s, N m at the joints."""
        q = np.empty(len(self.links))
        qd = np.empty(len(self.links))
        tau = np.empty(len(self.links))
        for j, link in enumerate(self.links):
            units, values = link.joint.units, link.values
            q[j] = units.increments_to_position(values['position_actual'])
            qd[j] = units.value_to_velocity(values['velocity_actual'])
            tau[j] = units.per_mille_to_torque(values['torque_actual'])
        return q, qd, tau

    # -- health --------------------------------------------------------------------------

    def health(self, now):
        """Take the EMCYs that came and check the heartbeats and states at now (monotonic
        s); latch a fault. Returns the new fault lines (empty when nothing new)."""
        lines = []
        while self._new_emcy:
            at, link, code, register = self._new_emcy.popleft()
            text = describe_emcy(code, register)
            self.emcys.append((at, link.joint.name, code, register, text))
            if code & 0xFF00:                           # 0x00xx: error reset / no error
                lines.append(f'drive {link.where}: EMCY {text}')
        consumer = self.config['heartbeat_consumer_ms'] * 1e-3
        for link in self.links:
            silent = link.heard_s is None or now - link.heard_s > consumer
            if silent and not link.lost:
                link.lost = True
                lines.append(f'drive {link.where} lost: no heartbeat for '
                             f'{1e3 * consumer:.0f} ms')
            if link.state is cia402.State.FAULT and not link.lost and not self.faulted:
                lines.append(f'drive {link.where} in fault')
        if lines:
            if not self.faulted:
                self.faults += 1
            self.faulted = True
            self.why = self.why or lines[0]
        return lines

    def reset(self, now):
        """The operator's reset (after a fault): faulted drives get a fault reset, lost drives
        that beat again are taken back. (done, why): done once nothing is lost or in fault
        any longer; the state machine then enables them again."""
        self._reset_asked = True
        consumer = self.config['heartbeat_consumer_ms'] * 1e-3
        for link in self.links:
            if link.lost and link.heard_s is not None and now - link.heard_s <= consumer:
                link.lost = False
                link.node.nmt.state = 'OPERATIONAL'
        lost = [link.where for link in self.links if link.lost]
        if lost:
            return False, f'drives still lost: {", ".join(lost)}'
        if not self.faulted:
            return True, 'no drive fault'
        return True, f'fault reset sent ({self.why})'

    def settle(self):
        """Clear the latch once every drive is back in operation enabled after a reset;
        True when it was cleared now."""
        if not (self.faulted and self._reset_asked):
            return False
        if all(not link.lost and link.state is cia402.State.OPERATION_ENABLED
               for link in self.links):
            self.faulted = False
            self.why = ''
            self._reset_asked = False
            return True
        return False

    def states(self):
        return {link.joint.name: (link.state.label if link.state else 'unknown')
                for link in self.links}

    def diagnostics(self, now):
        values = {f'drive_{link.joint.name}': (
            'LOST' if link.lost else link.state.label if link.state else 'unknown')
            for link in self.links}
        values['drive_fault'] = self.why or 'none'
        values['drive_faults'] = self.faults
        values['bus_cycles'] = self.cycles
        values['bus_cycles_incomplete'] = self.incomplete
        for at, joint, _code, _register, text in list(self.emcys)[-3:]:
            values[f'emcy_{joint}'] = f'{text} at {at:.3f} s'
        ages = [now - link.heard_s for link in self.links if link.heard_s is not None]
        if ages:
            values['heartbeat_age_max_ms'] = round(1e3 * max(ages), 1)
        return values

    def close(self):
        """Quick stop every drive, stop the master's heartbeat, disconnect."""
        for link in self.links:
            if link.lost:
                continue
            for mapping in self.config.rx:
                try:
                    link.node.network.send_message(
                        mapping.cob_id(link.joint.node_id),
                        mapping.pack({'controlword': cia402.Command.QUICK_STOP.value,
                                      'modes_of_operation': cia402.CST_MODE,
                                      'target_torque': 0}))
                except Exception:       # noqa: BLE001 - a bus already gone: nothing to stop
                    pass
        for network in self.networks.values():
            try:
                network.send_message(pdo.SYNC_COB_ID, b'')
            except Exception:           # noqa: BLE001
                pass
        for task in self.heartbeat or ():
            task.stop()
        for network in self.networks.values():
            network.disconnect()

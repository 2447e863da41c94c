"""drive_emulator: the leg's seven CiA 402 drives, emulated, with the leg's physics behind
them: the plant one layer down, for the CANopen driver (docs/canopen.md). No ROS.

Each drive is a python-canopen LocalNode on its bus (canopen/emulated.py: the EDS's object
dictionary, SDO, NMT, heartbeat, the CiA 402 state machine, PDOs by the mapping the driver
wrote, EMCY). Behind them, the plant engine of the graph's parameters (core/plants, as
plant_simulator's loop builds it) moves on its own clock at the base period, and at each
SYNC up to the SYNC's arrival: each drive then takes the RPDOs that came since the last SYNC
(the target torque acts from this SYNC on, delay_periods more SYNCs later, as the plant's
actuators), and answers with the position, velocity and torque sampled there. A drive in
operation enabled applies its target torque (within its 0x6072); any other drive applies its
fault reaction, the dynamic brake (-D qd with the plant's safe_damping: its motor's windings
short-circuited). The leg is held still until every drive has reached operation enabled
once, as its brakes would hold it.

Faults, each `KIND:JOINT@T` (T s after that first release; `+D` for D s):
    over_current, following_error   EMCY 0x2310 / 0x8611, the drive to fault
    silent                          the drive sends and hears nothing (for D s, or to the end)

Usage: drive_emulator --canopen CANOPEN_YAML [--graph-config PARAMS] [--fault ...]
"""
import argparse
import math
import signal
import sys
import threading
import time

import numpy as np

DYNAMIC_BRAKE = 'dynamic brake'
FAULT_KINDS = {'over_current': 0x2310, 'following_error': 0x8611, 'silent': None}


def parse_fault(text):
    """(kind, joint, at_s, for_s) of 'KIND:JOINT@T[+D]'; ValueError naming the field."""
    try:
        kind, rest = text.split(':', 1)
        joint, when = rest.split('@', 1)
        at, _, lasting = when.partition('+')
        at_s, for_s = float(at), float(lasting) if lasting else math.inf
    except ValueError:
        raise ValueError(f'--fault must be KIND:JOINT@T[+D] (--fault: {text!r})') from None
    if kind not in FAULT_KINDS:
        raise ValueError(f'--fault kind must be one of {sorted(FAULT_KINDS)} (--fault: {text!r})')
    if not (at_s >= 0 and for_s > 0):
        raise ValueError(f'--fault times must be T >= 0 and D > 0 s (--fault: {text!r})')
    return kind, joint, at_s, for_s


class Leg:
    """The plant engine behind the drives, stepped to each time it is asked for (s,
    monotonic), in steps of at most dt s, with each joint's torque held between SYNCs."""

    def __init__(self, p, setup, joints, dt):
        from exo_rmrctc.core.plants.engines import make_plant
        from exo_rmrctc.core.plants.sensors import Encoder
        self.plant = make_plant(p['engine'], setup.plant_model, setup.plant_friction, dt, p)
        q0, qd0, _ = setup.trajectory.sample_at(0.0)
        self.plant.reset(q0, qd0)
        self.plant.warm_up()
        self.encoder = Encoder(0, p['velocity_filter_hz'], dt)
        self.encoder.reset(self.plant.q, self.plant.qd)
        self.encoder.warm_up()
        self.velocity = np.array(self.plant.qd)
        self.dt = dt
        self.damping = np.asarray(p['safe_damping'], dtype=float)
        self.tau = np.zeros(len(joints))            # N m each drive acts with
        self.enabled = np.zeros(len(joints), dtype=bool)
        self.max_torque = np.asarray(p['effort_limit'], dtype=float)
        self.held = True                            # the brakes, until the first release
        self.released_s = None
        self.last_s = None
        self.lock = threading.Lock()
        self.steps = 0

    def advance(self, now):
        """Integrate the leg from the last call to now (s, monotonic)."""
        if self.last_s is None or self.held:
            self.last_s = now
            return
        elapsed = min(now - self.last_s, 50 * self.dt)
        if elapsed <= 0:
            return
        self.last_s = now
        steps = max(1, math.ceil(elapsed / self.dt - 1e-9))
        h = elapsed / steps
        plant = self.plant
        for _ in range(steps):
            braked = -self.damping * plant.qd
            torque = np.where(self.enabled, np.clip(self.tau, -self.max_torque,
                                                    self.max_torque), braked)
            plant.step(torque, h)
            _q, self.velocity = self.encoder.measure(plant.q, plant.qd, h)
            self.steps += 1

    def applied(self, j):
        """The torque joint j acts with now (N m): its command, or its dynamic brake."""
        if self.enabled[j]:
            return float(np.clip(self.tau[j], -self.max_torque[j], self.max_torque[j]))
        return float(-self.damping[j] * self.plant.qd[j])


class Emulator:
    """The drives of a CanopenConfig on their buses, with the Leg behind them."""

    def __init__(self, p, setup, config, faults, log=print):
        import canopen

        from exo_rmrctc.canopen.emulated import EmulatedDrive
        from exo_rmrctc.core.plants.sensors import CommandDelay
        self.config = config
        self.log = log
        # the physics first (its compiled kernels load now), then the drives on the buses
        self.leg = Leg(p, setup, config.joints, p['base_period_s'])
        self.networks = {}
        for bus in config.buses:
            network = canopen.Network()
            network.connect(**bus.can_kwargs())
            self.networks[bus.name] = network
        self.drives = [EmulatedDrive(j, self.networks[j.bus]) for j in config.joints]
        self.index = {j.name: i for i, j in enumerate(config.joints)}
        self.delays = {}
        for bus in config.buses:
            joints = [self.index[j.name] for j in config.joints_on(bus.name)]
            delay = CommandDelay(p['delay_periods'])
            delay.warm_up(len(joints))
            self.delays[bus.name] = (joints, delay)
            self.networks[bus.name].subscribe(0x080, lambda *_a, b=bus.name: self.on_sync(b))
        unknown = [f[1] for f in faults if f[1] not in self.index]
        if unknown:
            raise ValueError(f'--fault joint must be one of {list(self.index)} '
                             f'(joint: {unknown[0]!r})')
        self.faults = sorted(faults, key=lambda f: f[2])
        self.syncs = 0

    def boot(self):
        for drive in self.drives:
            drive.boot()

    def on_sync(self, bus):
        now = time.monotonic()
        leg = self.leg
        with leg.lock:
            leg.advance(now)
            joints, delay = self.delays[bus]
            taking = [j for j in joints if self.drives[j].on_sync(now)]
            targets = np.array([self.drives[j].target for j in joints], dtype=float)
            acting = delay.step(targets)
            for i, j in enumerate(joints):
                drive = self.drives[j]
                units = drive.joint.units
                leg.enabled[j] = drive.machine.torque_enabled and not drive.silent
                leg.tau[j] = units.per_mille_to_torque(acting[i])
            if leg.held and all(d.machine.torque_enabled for d in self.drives):
                leg.held = False
                leg.released_s = now
                self.log('drive_emulator: every drive in operation enabled: brakes released')
            self.syncs += 1
            for j in taking:
                drive = self.drives[j]
                units = drive.joint.units
                drive.transmit({
                    'position_actual': units.position_to_increments(leg.plant.q[j]),
                    'velocity_actual': units.velocity_to_value(leg.velocity[j]),
                    'torque_actual': units.torque_to_per_mille(leg.applied(j))})

    def tick(self, _k):
        """The leg's own clock (the base period), the drives' watchdogs and the faults."""
        now = time.monotonic()
        with self.leg.lock:
            self.leg.advance(now)
            for drive in self.drives:
                if drive.watch(now):
                    self.log(f'drive_emulator: {drive.joint.name} (node {drive.joint.node_id}):'
                             " the master's heartbeat lost: fault 0x8130")
            self._inject(now)

    def _inject(self, now):
        released = self.leg.released_s
        if released is None:
            return
        for fault in list(self.faults):
            kind, joint, at_s, for_s = fault
            drive = self.drives[self.index[joint]]
            if kind == 'silent' and drive.silent and now - released >= at_s + for_s:
                drive.set_silent(False, self.config['heartbeat_ms'])
                self.faults.remove(fault)
                self.log(f'drive_emulator: {joint} speaks again at {now - released:.3f} s')
            elif now - released >= at_s and not (kind == 'silent' and drive.silent):
                if kind == 'silent':
                    drive.set_silent(True, self.config['heartbeat_ms'])
                else:
                    drive.fault(FAULT_KINDS[kind], now, lasting_s=0.0)
                    self.faults.remove(fault)
                self.log(f'drive_emulator: fault injected: {kind} on {joint} (node '
                         f'{drive.joint.node_id}) at {now - released:.3f} s')

    def close(self):
        for network in self.networks.values():
            network.disconnect()


def main(argv=None):
    parser = argparse.ArgumentParser(prog='drive_emulator', description=__doc__.split('\n')[0])
    parser.add_argument('--graph-config', action='append', default=[],
                        help="the graph's parameter file(s) (default: the package's defaults)")
    parser.add_argument('--canopen', required=True,
                        help="the driver's CANopen file (config/canopen.yaml)")
    parser.add_argument('--fault', action='append', default=[], help='KIND:JOINT@T[+D]')
    args = parser.parse_args(argv)
    from exo_rmrctc.canopen import config as canopen_config
    from exo_rmrctc.core.params import load_config
    from exo_rmrctc.core.run_setup import build_setup
    from exo_rmrctc.ros.scheduling import DeadlineLoop
    try:
        graph = load_config(args.graph_config or None)
        p = graph['plant_simulator']
        config = canopen_config.load(args.canopen,
                                     graph['/**']['joints'], 1.0 / p['base_period_s'])
        faults = [parse_fault(f) for f in args.fault]
        emulator = Emulator(p, build_setup(graph), config, faults,
                            log=lambda text: print(text, flush=True))
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    loop = DeadlineLoop(p['base_period_s'], emulator.tick, catch_up=False, name='leg cycles')
    emulator.boot()
    loop.start()
    print(f'drive_emulator: {len(emulator.drives)} drives on '
          f'{", ".join(b.name for b in config.buses)}, waiting for the driver', flush=True)
    cpu0 = time.process_time()
    wall0 = time.monotonic()
    try:
        while not stop.is_set():
            stop.wait(0.2)
    finally:
        loop.stop()
        emulator.close()
    wall = time.monotonic() - wall0
    print(f'drive_emulator: {emulator.syncs} SYNCs, {emulator.leg.steps} leg steps, CPU '
          f'{100 * (time.process_time() - cpu0) / max(wall, 1e-9):.1f} % of a core over '
          f'{wall:.1f} s', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""canopen_driver: the leg's CiA 402 drives over CANopen, in the plant's seat (docs/canopen.md).

It takes plant_simulator's place behind the same topics and the same safety as
docs/hardware.md requires: its ROS name is `plant_simulator`, so that the graph's parameter
file gives it that section (the ActuatorGuard's limits, timeouts and heartbeat) and
`exo-rmrctc estop reset` reaches its ~/reset_estop. The drives, buses and units come from the
CANopen file named by its `canopen_config` parameter (config/canopen.yaml), checked whole
before anything is sent to a drive (canopen/config.py); the drives are configured by SDO and
started before the first cycle (canopen/master.py).

Each cycle of the base period, in a deadline thread: the commands that came pass the
ActuatorGuard (command watchdog, e-stop latch, operator heartbeat, effort, thermal and range
limits); a drive fault or a lost drive means the damping safe torque on every joint, until
~/reset_estop resets the drives and they are back in operation enabled, whence commands ramp
in over resume_ramp_s; the torques go out as RPDOs before one SYNC per bus, and the TPDOs
the drives answer become /joint_states, stamped at the SYNC. ~/start releases the brakes
(operation enabled), as plant_simulator's does; with start_paused false they are released
once commands come.

    canopen_driver --ros-args --params-file params.yaml -p canopen_config:=canopen.yaml
"""
import collections
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from exo_rmrctc.canopen import cia402
from exo_rmrctc.canopen import config as canopen_config
from exo_rmrctc.canopen.master import Master
from exo_rmrctc.core.safety import health
from exo_rmrctc.core.safety.actuator_guard import ActuatorGuard
from exo_rmrctc.core.safety.supervisor import damping_torque
from exo_rmrctc.core.safety.supervisor import Ramp
from exo_rmrctc.io import node_table
from exo_rmrctc.io import topics
from exo_rmrctc.nodes.plant_simulator import loop_priority
from exo_rmrctc.ros.diagnostics import Diagnostics
from exo_rmrctc.ros.estop import estop_interface
from exo_rmrctc.ros.estop import heartbeat_interface
from exo_rmrctc.ros.input_thread import MAX_TAKES
from exo_rmrctc.ros.input_thread import received_monotonic
from exo_rmrctc.ros.input_thread import subscribe_raw
from exo_rmrctc.ros.parameters import declare_parameters
from exo_rmrctc.ros.qos import input_profile
from exo_rmrctc.ros.qos import qos_profile
from exo_rmrctc.ros.run import run_node
from exo_rmrctc.ros.scheduling import DeadlineLoop

SEAT = 'plant_simulator'
LOG_PERIOD_S = 0.1


class CanopenDriver(Node):
    SPEC = node_table.node('canopen_driver')

    def __init__(self):
        super().__init__(SEAT)
        p = self.p = declare_parameters(self, 'plant_simulator')
        path = self.declare_parameter('canopen_config', '', ParameterDescriptor(
            description="the driver's CANopen file (config/canopen.yaml)",
            read_only=True)).value
        if not path:
            raise ValueError("canopen_config must name the driver's CANopen file "
                             "(canopen_config: '')")
        self.rate = 1.0 / p['base_period_s']
        self.config = canopen_config.load(path, p['joints'], self.rate)
        self.loads = self.config.loads(self.rate)
        self.guard = ActuatorGuard.from_params(p)
        self.guard.warm_up()
        self.ramp = Ramp(p['resume_ramp_s'])
        self.command = [0.0] * len(p['joints'])
        self.released = not p['start_paused']
        self.events = collections.deque(maxlen=100)
        self.closed = False
        self.state_codec = topics.joint_state_codec(p['joints'])
        self.command_codec = topics.by_name(topics.COMMANDS).codec(len(p['joints']))
        self.liveness_codec = topics.by_name(topics.LIVENESS).codec(len(p['joints']))
        self.state_pub = self.create_publisher(JointState, topics.JOINT_STATES,
                                               qos_profile(topics.JOINT_STATES))
        # (the first log call scans the loaded modules, seconds of the GIL on a loaded host:
        # before the buses' heartbeats run, which it would hold up past the drives' watchdog)
        for load in self.loads.values():
            self.get_logger().info(load.describe())
        self.master = Master(self.config, self.rate)
        self.master.start(p['effort_limit'])
        self.commands_in = subscribe_raw(self, Float64MultiArray, topics.COMMANDS,
                                         input_profile(topics.COMMANDS))
        self.liveness_in = subscribe_raw(self, Float64MultiArray, topics.LIVENESS,
                                         input_profile(topics.LIVENESS))
        estop_interface(self, self.guard.estop, reset=self.reset)
        heartbeat_interface(self, self.guard)
        self.create_service(Trigger, '~/start', self.on_start)
        Diagnostics(self, self.diagnostics, self.status)
        self.create_timer(LOG_PERIOD_S, self.log_events)
        self.get_logger().info(f'{len(self.master.links)} drives configured and started on '
                               f'{", ".join(self.loads)} at {self.rate:g} Hz')
        self.deadline = DeadlineLoop(p['base_period_s'], self.cycle, catch_up=False,
                                     priority=loop_priority(p['realtime_priority']),
                                     name='canopen cycles')
        self.deadline.start()
        # run_nodes closes the nodes it knows by their names, and this one has the plant's
        self.context.on_shutdown(self.close)

    def on_start(self, _request, response):
        self.released = True
        response.success, response.message = True, 'brakes released: operation enabled'
        return response

    def reset(self):
        """~/reset_estop: the guard's latches, and a fault reset of the drives."""
        now = time.monotonic()
        done, why = self.guard.reset(now)
        drives_done, drives_why = self.master.reset(now)
        return done and drives_done, f'{why}; {drives_why}'

    def cycle(self, _k):
        now = time.monotonic()
        guard, master = self.guard, self.master
        for _ in range(MAX_TAKES):
            taken = self.commands_in.take()
            if taken is None:
                break
            data, info = taken
            values, reason = self.command_codec.decode(data)
            _now, received = received_monotonic(info['received_timestamp'])
            if guard.accept(values, reason, now, received=received) is None:
                self.command = values
        for _ in range(MAX_TAKES):
            taken = self.liveness_in.take()
            if taken is None:
                break
            values, reason = self.liveness_codec.decode(taken[0])
            if reason is None:
                _now, received = received_monotonic(taken[1]['received_timestamp'])
                guard.on_liveness(values[0], now, received)
        q, qd, _effort = master.readings()
        for line in master.health(now):
            self.events.append(line)
        if master.settle():
            self.ramp.restart(now)
            self.events.append('drives back in operation enabled: commands ramp in')
        tau = guard.torque(now, q, qd, self.command, self.p['base_period_s'],
                           timed_out=guard.timed_out(now))
        safe = damping_torque(qd, self.p['safe_damping'], self.p['effort_limit'])
        out = safe if master.faulted else self.ramp.blend(now, tau, safe)
        target = (cia402.Target.ENABLED if self.released and guard.commands
                  else cia402.Target.HELD)
        stamp = time.time_ns()                   # the drives sample at the SYNC
        master.exchange(out, target)
        q, qd, effort = master.readings()
        if self.context.ok():                    # (not once the process shuts down)
            self.state_pub.publish(self.state_codec.encode(stamp, q, qd, effort))

    def log_events(self):
        while self.events:
            line = self.events.popleft()
            if line.startswith('drives back'):
                self.get_logger().warning(line)
            else:
                self.get_logger().error(f'{line}: the safe torque on every joint until '
                                        '~/reset_estop (`exo-rmrctc estop reset`)')

    def status(self):
        now = time.monotonic()
        own = self.guard.status(now)
        if self.master.faulted:
            return health.worst(own, health.Status(health.ERROR, self.master.why))
        states = self.master.states()
        held = [j for j, s in states.items() if s != 'operation enabled']
        if held:
            return health.worst(own, health.Status(health.STALE, 'drives not enabled: '
                                                   + ', '.join(held)))
        return own

    def diagnostics(self):
        now = time.monotonic()
        values = {'mode': 'canopen driver' + ('' if self.released else ', paused')
                  + (', SAFE TORQUE (drive fault)' if self.master.faulted else ''),
                  **self.guard.diagnostics(now), **self.master.diagnostics(now)}
        for load in self.loads.values():
            values.update(load.diagnostics())
        values.update(self.deadline.stats.summary())
        values['loop_scheduling'] = self.deadline.scheduling
        return values

    def parent_lost(self):
        self.guard.stop()

    def close(self):
        if self.closed:
            return
        self.closed = True
        self.deadline.stop()
        self.guard.stop()
        self.master.close()


def main(args=None):
    return run_node(CanopenDriver, args)


if __name__ == '__main__':
    raise SystemExit(main())

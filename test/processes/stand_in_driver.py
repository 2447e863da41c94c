"""A stand-in for a real driver in the plant simulator's place, as a driver author would write
one with this package (docs/hardware.md): the hardware (here a plant engine of core/plants/,
stepped at 1 kHz on the wall clock) behind an ActuatorGuard, /joint_states shaped as ros2_control's
joint_state_broadcaster publishes them (every joint of the robot, in its own order, frame_id
base_link, NaN where a joint has no such interface) and /diagnostics; its brakes hold the leg
until commands have flowed for BRAKES_RELEASE_S. It has none of what
only the simulator has: no friction topic, no /clock, no /robot_description, no start
service (a driver runs on its own).

Usage: python stand_in_driver.py PARAMS_YAML
"""
import argparse
import sys
import time

import numpy as np

# s of valid commands before the brakes let go: a controller that starts next to the leg
# ramps its torque in over resume_ramp_s (core/params.py), which the brakes must outlast
BRAKES_RELEASE_S = 0.5
# joint_state_broadcaster's order is the hardware's: the robot's other joints among the leg's
OTHER_JOINTS = ('right_hip_flexion', 'passive_toe')


def published_names(leg):
    leg = list(leg)
    return [OTHER_JOINTS[0], *leg[3:], OTHER_JOINTS[1], *leg[:3]]


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument('params')
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from exo_rmrctc.core.params import load_config
    from exo_rmrctc.core.plants.engines import make_plant
    from exo_rmrctc.core.run_setup import build_setup
    from exo_rmrctc.core.safety.actuator_guard import ActuatorGuard
    from exo_rmrctc.io import cdr
    from exo_rmrctc.io import topics
    from exo_rmrctc.nodes.plant_simulator import loop_priority
    from exo_rmrctc.ros.diagnostics import Diagnostics
    from exo_rmrctc.ros.qos import qos_profile
    from exo_rmrctc.ros.run import SWITCH_INTERVAL_S
    from exo_rmrctc.ros.scheduling import DeadlineLoop

    config = load_config(args.params)
    p = config['plant_simulator']
    setup = build_setup(config)
    leg = list(config['/**']['joints'])
    names = published_names(leg)
    where = [names.index(j) for j in leg]

    rclpy.init()
    node = Node('exo_driver')
    plant = make_plant('builtin', setup.plant_model, setup.plant_friction, p['base_period_s'], p)
    q0, qd0, _ = setup.trajectory.sample_at(0.0)
    plant.reset(q0, qd0)
    plant.warm_up()
    guard = ActuatorGuard.from_params(p)
    guard.warm_up()
    codec = topics.by_name(topics.COMMANDS).codec(len(leg))
    latest = {'command': np.zeros(len(leg)), 'since': None}

    def on_command(data):
        values, reason = codec.decode(data)
        now = time.monotonic()
        if guard.accept(values, reason, now) is None:
            latest['command'] = np.array(values, dtype=float)
            if latest['since'] is None:
                latest['since'] = now

    node.create_subscription(Float64MultiArray, topics.COMMANDS, on_command,
                             qos_profile(topics.COMMANDS), raw=True)
    qos = qos_profile(topics.JOINT_STATES)
    states = node.create_publisher(JointState, topics.JOINT_STATES, qos)
    full = len(names)

    dt = p['base_period_s']
    last = {'t': None}

    def cycle(_k):
        # the hardware moves for the time that passed, whatever the loop's jitter
        now = time.monotonic()
        elapsed = dt if last['t'] is None else min(max(now - last['t'], 0.1 * dt), 10 * dt)
        last['t'] = now
        if latest['since'] is not None and now - latest['since'] >= BRAKES_RELEASE_S:
            steps = max(1, round(elapsed / dt))
            for _ in range(steps):
                plant.step(guard.torque(now, plant.q, plant.qd, latest['command'],
                                        elapsed / steps), elapsed / steps)
        position, velocity, effort = np.zeros(full), np.full(full, np.nan), np.zeros(full)
        position[where], velocity[where], effort[where] = plant.q, plant.qd, plant.applied
        velocity[names.index(OTHER_JOINTS[0])] = 0.0      # the other leg's, not the toe's
        if not rclpy.ok():          # shutting down: the context is gone
            return
        states.publish(cdr.encode_joint_state(time.time_ns(), names, position, velocity,
                                              effort, frame_id=topics.STATE_FRAME))

    Diagnostics(node, lambda: {'mode': guard.mode, **guard.diagnostics(time.monotonic())},
                lambda: guard.status(time.monotonic()))
    # a driver's loop is real-time, as the plant simulator's (nodes/plant_simulator.py)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    loop = DeadlineLoop(dt, cycle, catch_up=False, name='driver cycles',
                        priority=loop_priority(p['realtime_priority']))
    loop.start()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        loop.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

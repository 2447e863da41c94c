"""`estop`, `mode` and `start`: what an operator does to the running graph."""
import os
import sys

from exo_rmrctc.cli.args import add_command
from exo_rmrctc.cli.args import DOMAIN_ID
from exo_rmrctc.cli.args import number


def _operator_node(domain_id, name):
    """An rclpy node of the operator's in the graph's domain (rclpy initialised)."""
    import rclpy

    from exo_rmrctc.launcher.processes import ros_environment
    env = ros_environment(domain_id)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    rclpy.init(args=None)
    return rclpy.create_node(name)


def _call(node, service, wait):
    """Call a std_srvs/Trigger service; its response, or None with no service or answer."""
    import rclpy
    from std_srvs.srv import Trigger
    client = node.create_client(Trigger, service)
    if not client.wait_for_service(timeout_sec=wait):
        return None
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=wait)
    return future.result()


def heartbeat(node, rate_hz, duration_s):
    """Be the operator device: true on /exo/heartbeat at rate_hz for duration_s (0: until
    interrupted), then one false (the device let go)."""
    import time

    import rclpy
    from std_msgs.msg import Bool

    from exo_rmrctc.io import topics
    from exo_rmrctc.ros.qos import qos_profile
    pub = node.create_publisher(Bool, topics.HEARTBEAT, qos_profile(topics.HEARTBEAT))
    period = 1.0 / rate_hz
    end = time.monotonic() + duration_s if duration_s else float('inf')
    beats = 0
    try:
        next_at = time.monotonic()
        while time.monotonic() < end:
            pub.publish(Bool(data=True))
            beats += 1
            next_at += period
            rclpy.spin_once(node, timeout_sec=max(0.0, next_at - time.monotonic()))
    except KeyboardInterrupt:
        pass
    finally:
        pub.publish(Bool(data=False))
    return beats


def cmd_estop(args):
    """Publish /exo/estop (latched), call every node's ~/reset_estop, or be the operator
    device's heartbeat."""
    import time

    import rclpy
    from std_msgs.msg import Bool

    from exo_rmrctc.io import topics
    from exo_rmrctc.io.node_table import offering
    from exo_rmrctc.ros.estop import ESTOP_QOS
    node = _operator_node(args.domain_id, 'exo_rmrctc_estop')
    code = 0
    try:
        if args.action == 'heartbeat':
            beats = heartbeat(node, args.rate, args.duration)
            print(f'{topics.HEARTBEAT}: {beats} beats at {args.rate:g} Hz, then false')
        elif args.action in ('on', 'off'):
            pub = node.create_publisher(Bool, topics.ESTOP, ESTOP_QOS)
            end = time.monotonic() + args.wait
            while time.monotonic() < end and pub.get_subscription_count() == 0:
                rclpy.spin_once(node, timeout_sec=0.05)
            pub.publish(Bool(data=args.action == 'on'))
            heard = pub.get_subscription_count()
            print(f'{topics.ESTOP}: {args.action == "on"} ({heard} subscribers)')
            end = time.monotonic() + 0.5          # latched: let the subscribers take it
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            if not heard:
                # the latched message goes with this process's writer: no node will see it
                print(f'error: no node subscribed to {topics.ESTOP} within {args.wait:g} s '
                      f'(domain {args.domain_id}): the e-stop reached no one', file=sys.stderr)
                code = 1
        else:
            for name in offering(topics.RESET_ESTOP):
                result = _call(node, f'/{name}/{topics.RESET_ESTOP}', args.wait)
                print(f'{name}: {result.message if result else "no ~/reset_estop answer"}')
                code |= 0 if result and result.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def _plant_or_driver(node, plant, wait):
    """'plant' once the plant's ~/start is there, 'driver' once a node other than the plant
    publishes /joint_states (a driver in its place, which starts on its own), None when
    neither shows within wait s. A container builds its nodes one after another, so the
    trajectory's service can be there seconds before the plant's."""
    import time

    import rclpy
    from std_srvs.srv import Trigger

    from exo_rmrctc.io import topics
    plant_name = plant.split('/')[1]
    client = node.create_client(Trigger, plant)
    end = time.monotonic() + wait
    while time.monotonic() < end:
        if client.service_is_ready():
            return 'plant'
        if any(info.node_name != plant_name
               for info in node.get_publishers_info_by_topic(topics.JOINT_STATES)):
            return 'driver'
        rclpy.spin_once(node, timeout_sec=0.1)
    return None


def cmd_start(args):
    """Start a graph whose nodes were started by hand (`ros2 run`, the node executables), as
    `run` starts its own: the plant's ~/start (its brakes), or nothing where a driver takes
    its place, then, after the real-time stagger, the trajectory's."""
    import rclpy
    from std_srvs.srv import Trigger

    from exo_rmrctc.core.loops.schedule import RealTime
    from exo_rmrctc.io import node_table
    from exo_rmrctc.io import topics
    from exo_rmrctc.launcher.launcher_node import call_start
    from exo_rmrctc.launcher.launcher_node import spin_for
    node = _operator_node(args.domain_id, 'exo_rmrctc_start')
    plant, trajectory = node_table.start_services()
    try:
        client = node.create_client(Trigger, trajectory)
        if not client.wait_for_service(timeout_sec=args.wait):
            print(f'error: no {trajectory} within {args.wait:g} s (domain {args.domain_id}): '
                  'start the nodes first', file=sys.stderr)
            return 1
        found = _plant_or_driver(node, plant, args.wait)
        if found is None:
            print(f'error: no {plant} and no driver publishing {topics.JOINT_STATES} within '
                  f'{args.wait:g} s (domain {args.domain_id}): start the plant or the driver',
                  file=sys.stderr)
            return 1
        if found == 'plant':
            call_start(node, plant, timeout=args.wait)
            print(f'{plant}: started')
            spin_for(node, RealTime.start_stagger_s)
        else:
            print(f'no {plant}: the driver publishing {topics.JOINT_STATES} runs on its own')
        call_start(node, trajectory, timeout=args.wait)
        print(f'{trajectory}: started')
    except (TimeoutError, RuntimeError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def cmd_mode(args):
    """Switch the joint controller's operating mode (~/set_mode/<mode>)."""
    import rclpy
    node = _operator_node(args.domain_id, 'exo_rmrctc_mode')
    try:
        result = _call(node, f'/joint_controller/set_mode/{args.mode}', args.wait)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if result is None:
        print(f'joint_controller: no ~/set_mode/{args.mode} answer within {args.wait:g} s')
        return 1
    print(f'joint_controller: {result.message}')
    return 0 if result.success else 1


def _add_domain(p):
    p.add_argument('--domain-id', type=DOMAIN_ID, default=os.environ.get('ROS_DOMAIN_ID', '0'),
                   help='the ROS 2 domain of the graph (default: ROS_DOMAIN_ID, else 0)')


def add_parsers(sub):
    from exo_rmrctc.core.control.modes import MODES
    wait = number('--wait', float, 0.0, 600.0, lo_open=True, unit='s')
    p = add_command(
        sub, 'estop', 'engage (on) or release (off) /exo/estop, reset it on every node once '
        'released (reset), or be the operator device (heartbeat: true on /exo/heartbeat until '
        'interrupted, then false)',
        ['exo-rmrctc estop on', 'exo-rmrctc estop off && exo-rmrctc estop reset',
         'exo-rmrctc estop heartbeat --rate 10'],
        description="The operator's safety on a running graph (docs/safety.md). on: the "
        'controller and the plant hold the damping safe torque, latched; off, then reset: '
        'control resumes, ramped. heartbeat: this command is the operator device the plant '
        'watches when its heartbeat_timeout_s is set. Exit 1 when no node heard it.')
    p.add_argument('action', choices=('on', 'off', 'reset', 'heartbeat'),
                   help='on, off, reset or heartbeat')
    _add_domain(p)
    p.add_argument('--wait', type=wait, default=5.0, help='s to wait for the graph')
    p.add_argument('--rate', type=number('--rate', float, 0.0, 1000.0, lo_open=True,
                                         unit='Hz'), default=10.0,
                   help='heartbeat: beats per s (default 10)')
    p.add_argument('--duration', type=number('--duration', float, 0.0, 1e6, unit='s'),
                   default=0.0, help='heartbeat: s to beat for (default 0: until Ctrl-C)')
    p.set_defaults(func=cmd_estop)
    p = add_command(
        sub, 'start', "start a graph whose nodes were started by hand: the plant's ~/start, "
        "then the trajectory's, as run does", ['exo-rmrctc start', 'exo-rmrctc start --wait 30'],
        description='Nodes started by hand (a container, `ros2 run`, the node executables) '
        'wait: the plant with its brakes on, the trajectory at its start. This calls the '
        "plant's ~/start (a driver in its place may have none), then the trajectory's, as "
        '`run` does; exit 1 naming what did not answer.')
    _add_domain(p)
    p.add_argument('--wait', type=wait, default=10.0, help='s to wait for the graph')
    p.set_defaults(func=cmd_start)
    p = add_command(
        sub, 'mode', "switch the joint controller's operating mode, ramped: track, hold (a "
        'damped hold of the pose), gravity_compensation, zero_torque (docs/safety.md)',
        ['exo-rmrctc mode hold', 'exo-rmrctc mode track'],
        description="The joint controller's operating mode on a running graph, the torque "
        'ramped from one mode to the next (docs/safety.md): track (the controller), hold (a '
        "damped hold of the pose), gravity_compensation (the leg's weight carried, the wearer "
        'moves it) or zero_torque.')
    p.add_argument('mode', choices=MODES, help=', '.join(MODES))
    _add_domain(p)
    p.add_argument('--wait', type=wait, default=5.0, help='s to wait for the graph')
    p.set_defaults(func=cmd_mode)

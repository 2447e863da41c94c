"""`estop`: what an operator does to the running graph."""
import os

from exo_rmrctc.cli.args import DOMAIN_ID
from exo_rmrctc.cli.args import number


def cmd_estop(args):
    """Publish /exo/estop (latched) or call every node's ~/reset_estop."""
    import time

    import rclpy
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    from exo_rmrctc.graph.processes import ros_environment
    from exo_rmrctc.io import topics
    from exo_rmrctc.io.graph import offering
    from exo_rmrctc.ros.estop import ESTOP_QOS
    env = ros_environment(args.domain_id)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    rclpy.init(args=None)
    node = rclpy.create_node('exo_rmrctc_estop')
    code = 0
    try:
        if args.action in ('on', 'off'):
            pub = node.create_publisher(Bool, topics.ESTOP, ESTOP_QOS)
            end = time.monotonic() + args.wait
            while time.monotonic() < end and pub.get_subscription_count() == 0:
                rclpy.spin_once(node, timeout_sec=0.05)
            pub.publish(Bool(data=args.action == 'on'))
            print(f'{topics.ESTOP}: {args.action == "on"} '
                  f'({pub.get_subscription_count()} subscribers)')
            end = time.monotonic() + 0.5          # latched: let the subscribers take it
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
        else:
            for name in offering(topics.RESET_ESTOP):
                client = node.create_client(Trigger, f'/{name}/{topics.RESET_ESTOP}')
                if not client.wait_for_service(timeout_sec=args.wait):
                    print(f'{name}: no ~/reset_estop service')
                    code = 1
                    continue
                future = client.call_async(Trigger.Request())
                rclpy.spin_until_future_complete(node, future, timeout_sec=args.wait)
                result = future.result()
                print(f'{name}: {result.message if result else "no answer"}')
                code |= 0 if result and result.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def add_parsers(sub):
    p = sub.add_parser('estop', help='engage (on) or release (off) /exo/estop, or reset it '
                       'on every node once released (reset)')
    p.add_argument('action', choices=('on', 'off', 'reset'))
    p.add_argument('--domain-id', type=DOMAIN_ID, default=os.environ.get('ROS_DOMAIN_ID', '0'))
    p.add_argument('--wait', type=number('--wait', float, 0.0, 600.0, lo_open=True, unit='s'),
                   default=5.0, help='s to wait for the graph')
    p.set_defaults(func=cmd_estop)

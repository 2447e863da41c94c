"""The operator's inputs as every driver takes them: /exo/estop (latched), ~/reset_estop and
the heartbeat (/exo/heartbeat)."""
from rclpy.event_handler import SubscriptionEventCallbacks

from exo_rmrctc.io.topics import ESTOP
from exo_rmrctc.io.topics import HEARTBEAT
from exo_rmrctc.ros.input_thread import received_monotonic
from exo_rmrctc.ros.qos import estop_any_publisher_profile
from exo_rmrctc.ros.qos import input_profile
from exo_rmrctc.ros.qos import qos_profile

__all__ = ['ESTOP_QOS', 'estop_interface', 'heartbeat_interface']

ESTOP_QOS = qos_profile(ESTOP)


def estop_interface(node, estop, on_engage=None, reset=None):
    """Subscribe `estop` (core.safety.supervisor.EStop) to /exo/estop and offer ~/reset_estop
    (std_srvs/Trigger): the reset succeeds only once false has been published. on_engage()
    is called when it engages. reset() -> (done, why), if given, resets instead of
    estop.reset() (a driver's guard resets its heartbeat latch with it)."""
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    def on_estop(msg):
        was = estop.engaged
        estop.on_message(msg.data)
        if estop.engaged and not was:
            node.get_logger().error('E-STOP engaged: safe torque until ~/reset_estop')
            if on_engage is not None:
                on_engage()

    def on_reset(_request, response):
        response.success, response.message = (reset or estop.reset)()
        node.get_logger().warning(f'reset_estop: {response.message}')
        return response

    def unmatched(info):
        node.get_logger().error(
            f'{ESTOP}: a publisher offers QoS this node cannot match (policy '
            f'{info.last_policy_kind}), so its e-stop would not arrive: publish with the '
            'default deadline, lifespan and liveliness (reliability and durability may be '
            'either), e.g. `exo-rmrctc estop on`')

    # Two subscriptions: the latched one, which a stop pressed before this node started
    # reaches (from a transient-local publisher), and one that matches a publisher of any
    # QoS. A message may arrive on both; the latch takes it twice to the same state.
    node.create_subscription(Bool, ESTOP, on_estop, ESTOP_QOS, event_callbacks=(
        SubscriptionEventCallbacks(incompatible_qos=lambda _info: None)))   # the other serves
    node.create_subscription(Bool, ESTOP, on_estop, estop_any_publisher_profile(),
                             event_callbacks=SubscriptionEventCallbacks(
                                 incompatible_qos=unmatched))
    node.create_service(Trigger, '~/reset_estop', on_reset)


def heartbeat_interface(node, guard):
    """Feed `guard` (core.safety.actuator_guard.ActuatorGuard) the operator heartbeat, each
    beat at the monotonic time rmw received it. The callback runs in the node's executor, which
    a loaded host can hold up for longer than the timeout: a beat stamped when it was taken
    would count from then, and the leg would go on after its device died."""
    from std_msgs.msg import Bool

    def on_beat(msg, info):
        guard.on_heartbeat(msg.data, received_monotonic(info['received_timestamp'])[1])

    # (taken, and recorded, whether watched or not: the guard decides what it means)
    node.create_subscription(Bool, HEARTBEAT, on_beat, input_profile(HEARTBEAT))

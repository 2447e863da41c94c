"""The rclpy QoS profiles of the topic contract (io/topics.py holds the policies as data)."""
from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

from exo_rmrctc.io.topics import depth
from exo_rmrctc.io.topics import ESTOP
from exo_rmrctc.io.topics import LATCHED
from exo_rmrctc.io.topics import RECORDER_DEPTH
from exo_rmrctc.io.topics import STREAMS

__all__ = ['qos_profile', 'input_profile', 'recorder_profile', 'graph_entry_profile',
           'estop_any_publisher_profile']


def qos_profile(name):
    """The rclpy QoSProfile of a contract topic."""
    if name in LATCHED:
        # latched, so a node that starts (or restarts) after the stop was pressed, or after
        # the description was published, sees it
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth(name),
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth(name),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def input_profile(name):
    """The QoS a node takes a contract topic with: the topic's own, but best effort for the
    streams (topics.STREAMS), where a message that is lost is never worth waiting for. A
    reliable reader hands each writer's samples over in sequence: once it has lost some (its
    process stalled longer than its buffers last), it holds back every newer one until the
    lost ones are resent, all stale by then. It asks for them only when the writer's
    heartbeat tells it what the writer holds, and a writer whose keep-last history is not
    yet full sends that only every 3 s (Fast DDS's default; the 100 Hz reference's history
    of topics.DEPTH holds 10 s). After a 2 s SIGSTOP of its process the model node heard its
    reference 0.5-4 s later than that in most stalls and the joint controller answered the
    states 0.07-1.1 s after SIGCONT; best effort: within 0.02 s in every stall
    (test/processes/test_faults.py stalls each node's process). A best-effort reader matches
    the graph's reliable writers and any other."""
    qos = qos_profile(name)
    if name in STREAMS:
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    return qos


def recorder_profile(name):
    """The recorder's subscription QoS for a contract topic: the topic's own, RECORDER_DEPTH
    deep unless latched; the e-stop's matches a publisher of any QoS."""
    if name == ESTOP:
        return estop_any_publisher_profile()
    qos = qos_profile(name)
    if name not in LATCHED:
        qos.depth = RECORDER_DEPTH
    return qos


def graph_entry_profile(name):
    """The QoS of a container node's DDS subscription to a topic it takes from the container's
    bus (ros/local_bus.py): the topic's own, but transient local, which no publisher of the
    graph offers. It puts the subscription in the ROS graph, as `ros2 topic info` and the
    launcher see it, without DDS delivering the container's own messages to it a second
    time."""
    qos = qos_profile(name)
    qos.depth = 1
    qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def estop_any_publisher_profile():
    """The e-stop subscription that matches a publisher of any QoS: best effort and volatile
    ask the least of a writer (a dashboard's, `ros2 topic pub`'s). The nodes take it beside
    the latched one, which a stop pressed before they started reaches."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)

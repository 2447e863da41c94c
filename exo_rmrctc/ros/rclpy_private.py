"""Every use of rclpy's private API, in one place, checked against the rclpy it was written for.

The 1 kHz inputs need what rclpy's public API does not offer: a subscription on a node's own
handle that no executor sees, taken as serialized bytes without waiting, and a persistent
wait set over such subscriptions (ros/input_thread.py says why). These are rclpy's C
extension types, the same that `rclpy.wait_for_message` and the executors use. They were
written against rclpy 7.1 (ROS 2 Jazzy); at import this module checks that the running
rclpy is that version and has every name used, and says which is missing otherwise, instead
of a node failing later on an attribute error.
"""
import contextlib
import importlib.metadata
import pathlib
import re
import warnings

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.type_support import check_is_valid_msg_type

__all__ = ['WRITTEN_FOR', 'rclpy_version', 'RCLError', 'RawSubscription', 'WaitSet']

WRITTEN_FOR = (7, 1)
_USED = ('Subscription', 'WaitSet', 'RCLError')


def rclpy_version():
    """(major, minor, patch) of the running rclpy, or None if it cannot be told: from the
    wheel's metadata in a virtual environment, else from the ament package.xml beside it."""
    try:
        text = importlib.metadata.version('ros-jazzy-rclpy')
    except importlib.metadata.PackageNotFoundError:
        text = None
        try:
            from ament_index_python.packages import get_package_share_directory
            xml = pathlib.Path(get_package_share_directory('rclpy')) / 'package.xml'
            found = re.search(r'<version>([^<]+)</version>', xml.read_text())
            text = found.group(1) if found else None
        except Exception:         # noqa: BLE001 - no ament index: the version is unknown
            text = None
    numbers = re.findall(r'\d+', text or '')
    return tuple(int(x) for x in numbers[:3]) if len(numbers) >= 2 else None


def _check():
    missing = [name for name in _USED if not hasattr(_rclpy, name)]
    if missing:
        raise ImportError(f'rclpy {rclpy_version()} lacks the private API this package uses '
                          f'(written for rclpy {WRITTEN_FOR[0]}.{WRITTEN_FOR[1]}, ROS 2 '
                          f'Jazzy): {", ".join(missing)}')
    version = rclpy_version()
    if version is not None and version[:2] != WRITTEN_FOR:
        warnings.warn(f'rclpy {".".join(map(str, version))}: exo_rmrctc uses private rclpy '
                      f'API written for {WRITTEN_FOR[0]}.{WRITTEN_FOR[1]} (ROS 2 Jazzy); '
                      'check ros/rclpy_private.py against it', RuntimeWarning, stacklevel=2)


_check()
RCLError = _rclpy.RCLError


class RawSubscription:
    """A subscription on `node`'s own handle that no executor sees, taking serialized bytes.

    The node's graph entry, name and remappings are those of create_subscription. take()
    returns (bytes, message info) or None without waiting: what a deadline loop needs to
    collect the commands that arrived since its last cycle, with no thread woken for them.
    """

    def __init__(self, node, msg_type, topic, qos):
        check_is_valid_msg_type(msg_type)      # loads the type support, as create_subscription
        with node.handle:                      # rcl applies the node's remappings
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                              qos.get_c_qos_profile())
        self.msg_type = msg_type
        self.topic = topic
        self.depth = qos.depth

    def take(self):
        return self.handle.take_message(self.msg_type, True)

    def destroy(self):
        self.handle.destroy_when_not_in_use()


class WaitSet:
    """One persistent wait set over raw subscriptions and guard conditions of a context.

    Use as a context manager, which holds every handle (none is destroyed while waited on);
    wait(timeout_ns, guard_conditions) returns the subscriptions that have a message.
    """

    def __init__(self, subscriptions, guard_conditions, context):
        self.subscriptions = list(subscriptions)
        self.guards = list(guard_conditions)
        self.context = context
        self._stack = None
        self._wait_set = None

    def __enter__(self):
        self._stack = contextlib.ExitStack()
        for sub in self.subscriptions:
            self._stack.enter_context(sub.handle)
        for guard in self.guards:
            self._stack.enter_context(guard.handle)
        self._stack.enter_context(self.context.handle)
        self._wait_set = _rclpy.WaitSet(len(self.subscriptions), len(self.guards), 0, 0, 0, 0,
                                        self.context.handle)
        return self

    def __exit__(self, *exc):
        self._stack.close()

    def wait(self, timeout_ns):
        ws = self._wait_set
        ws.clear_entities()
        for sub in self.subscriptions:
            ws.add_subscription(sub.handle)
        for guard in self.guards:
            ws.add_guard_condition(guard.handle)
        ws.wait(timeout_ns)
        ready = ws.get_ready_entities('subscription')
        return [sub for sub in self.subscriptions if sub.handle.pointer in ready]

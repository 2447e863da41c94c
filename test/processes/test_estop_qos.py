"""The e-stop from publishers of every QoS a user's tool may have, each a real publisher in
this test's process, into a plant_simulator process; and a latched stop that reaches a node
started after it was pressed."""
import time

from conftest import node_command
import pytest

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]


def _params(tmp_path):
    from exo_rmrctc.core.params import load_config
    path = tmp_path / 'params.yaml'
    path.write_text(load_config().to_yaml())
    return path


class Watcher:
    """The test's node: publishers, the reset services and the nodes' /diagnostics."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy
        rclpy.init()
        self.node = rclpy.create_node('estop_qos_test')
        self.status = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diag, 10)

    def on_diag(self, msg):
        for status in msg.status:
            self.status[status.name] = {kv.key: kv.value for kv in status.values}

    def spin_until(self, predicate, timeout):
        import rclpy
        end = time.monotonic() + timeout
        while time.monotonic() < end and not predicate():
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return predicate()

    def value(self, node, key):
        return self.status.get(node, {}).get(key)

    def reset(self, node):
        import rclpy
        from std_srvs.srv import Trigger
        client = self.node.create_client(Trigger, f'/{node}/reset_estop')
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        self.node.destroy_client(client)
        return future.result().success

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def watcher(ros_env):
    w = Watcher()
    yield w
    w.close()


def _profile(reliability, durability):
    from rclpy.qos import DurabilityPolicy
    from rclpy.qos import QoSProfile
    from rclpy.qos import ReliabilityPolicy
    return QoSProfile(depth=1, reliability=getattr(ReliabilityPolicy, reliability),
                      durability=getattr(DurabilityPolicy, durability))


def test_an_estop_from_a_publisher_of_any_qos_engages(tmp_path, ros_env, processes, watcher):
    from std_msgs.msg import Bool
    params = _params(tmp_path)
    processes(node_command('plant_simulator', '--params-file', str(params)), ros_env,
              tmp_path / 'plant.log')
    assert watcher.spin_until(lambda: watcher.value('plant_simulator', 'estop_engaged')
                              == 'False', 60.0)
    cases = [('RELIABLE', 'VOLATILE'), ('BEST_EFFORT', 'VOLATILE'),
             ('RELIABLE', 'TRANSIENT_LOCAL'), ('BEST_EFFORT', 'TRANSIENT_LOCAL')]
    for k, (reliability, durability) in enumerate(cases, start=1):
        pub = watcher.node.create_publisher(Bool, '/exo/estop', _profile(reliability,
                                                                         durability))
        assert watcher.spin_until(lambda p=pub: p.get_subscription_count() >= 1, 20.0), \
            (reliability, durability)
        watcher.spin_until(lambda: False, 0.3)      # the writer matches a little later
        pub.publish(Bool(data=True))
        assert watcher.spin_until(lambda k=k: watcher.value(
            'plant_simulator', 'estop_engagements') == str(k), 10.0), (reliability, durability)
        assert watcher.value('plant_simulator', 'estop_engaged') == 'True'
        pub.publish(Bool(data=False))
        assert watcher.spin_until(lambda: watcher.reset('plant_simulator'), 10.0)
        assert watcher.spin_until(lambda: watcher.value(
            'plant_simulator', 'estop_engaged') == 'False', 10.0)
        watcher.node.destroy_publisher(pub)


def test_a_latched_estop_reaches_a_node_started_after_it(tmp_path, ros_env, processes,
                                                         watcher):
    from std_msgs.msg import Bool

    from exo_rmrctc.io.topics import ESTOP
    from exo_rmrctc.ros.qos import qos_profile
    pub = watcher.node.create_publisher(Bool, ESTOP, qos_profile(ESTOP))   # as `estop on`
    pub.publish(Bool(data=True))
    processes(node_command('plant_simulator', '--params-file', str(_params(tmp_path))),
              ros_env, tmp_path / 'plant.log')
    assert watcher.spin_until(lambda: watcher.value('plant_simulator', 'estop_engaged')
                              == 'True', 60.0)
    assert watcher.value('plant_simulator', 'estop_engagements') == '1'


def test_an_estop_that_no_node_hears_fails_and_says_so(ros_env):
    # A graph that is not running (or runs on another domain): the latched message goes with
    # the command's own writer, so no node will ever see it; the operator must know
    import subprocess
    import sys
    done = subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'estop', 'on', '--wait',
                           '0.5'], env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, (done.stdout, done.stderr)
    assert done.stderr.strip().splitlines() == [
        f'error: no node subscribed to /exo/estop within 0.5 s (domain '
        f'{ros_env["ROS_DOMAIN_ID"]}): the e-stop reached no one'], done.stderr

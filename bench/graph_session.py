"""What the benches that drive a graph by hand share: a ROS domain of their own, the bench's
node, the node processes it starts, and their end (SIGINT, then SIGKILL after 5 s)."""
import contextlib
import os
import signal
import subprocess


@contextlib.contextmanager
def graph_session(domain, node_name):
    """(env, spawn(args, env, log) -> Popen, the bench's rclpy node) on `domain`, localhost
    discovery; every process spawned is ended, and rclpy shut down, on the way out."""
    import rclpy
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    started = []

    def spawn(args, env, log):
        p = subprocess.Popen(args, stdout=open(log, 'w'), stderr=subprocess.STDOUT, env=env,
                             start_new_session=True)
        started.append(p)
        return p
    rclpy.init()
    node = rclpy.create_node(node_name)
    try:
        yield env, spawn, node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in started:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in started:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)

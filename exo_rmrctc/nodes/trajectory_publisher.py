"""trajectory_publisher: the reference (position, velocity, acceleration) on /exo/reference.

Real time: an absolute-deadline loop at base_period * rate_ratio (the model rate by default);
the scenario holds its first pose until ~/start is called, then runs once and holds its last
pose. Lockstep: one sample per /clock message (plant_simulator's clock_ratio steps), at that
sim time (the scenario starts at sim time 0).
"""
import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from exo_rmrctc.core.simulator import trajectory_from
from exo_rmrctc.io.topics import REFERENCE_FIELDS
from exo_rmrctc.nodes.common import DeadlineLoop
from exo_rmrctc.nodes.common import declare_parameters
from exo_rmrctc.nodes.common import Diagnostics
from exo_rmrctc.nodes.common import labelled_array
from exo_rmrctc.nodes.common import now_ns
from exo_rmrctc.nodes.common import QOS
from exo_rmrctc.nodes.common import run_node


class TrajectoryPublisher(Node):

    def __init__(self):
        super().__init__('trajectory_publisher')
        p = self.params = declare_parameters(self, 'trajectory_publisher')
        self.trajectory = trajectory_from(p)      # validates the range of motion at load
        self.start_ns = None
        self.published = 0
        self.pub = self.create_publisher(Float64MultiArray, '/exo/reference', QOS)
        self.create_service(Trigger, '~/start', self.on_start)
        if p['lockstep']:
            self.loop = None
            self.create_subscription(Clock, '/clock', self.on_clock, QOS)
        else:
            # below the model node and the 1 kHz loops, above everything else
            self.loop = DeadlineLoop(p['base_period_s'] * p['rate_ratio'], self.cycle,
                                     priority=max(0, p['realtime_priority'] - 10)
                                     if p['realtime_priority'] else 0)
            self.loop.start()
        Diagnostics(self, self.diagnostics)

    def on_start(self, _request, response):
        if self.start_ns is None:
            self.start_ns = now_ns(self)
        response.success = True
        response.message = f'trajectory of {self.trajectory.duration:g} s started'
        return response

    def publish(self, stamp_ns, t_traj):
        """The sample at t_traj; before the start (None) and after the end, the first or last
        pose held at rest."""
        held = t_traj is None or t_traj >= self.trajectory.duration
        t_traj = 0.0 if t_traj is None else min(t_traj, self.trajectory.duration)
        q, qd, qdd = self.trajectory.sample_at(t_traj)
        if held:
            qd, qdd = np.zeros_like(qd), np.zeros_like(qdd)
        self.pub.publish(labelled_array(stamp_ns * 1e-9, [q, qd, qdd], REFERENCE_FIELDS))
        self.published += 1

    def cycle(self, _k):
        stamp = now_ns(self)
        self.publish(stamp, None if self.start_ns is None else (stamp - self.start_ns) * 1e-9)

    def on_clock(self, msg):
        stamp = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        self.publish(stamp, stamp * 1e-9)

    def diagnostics(self):
        values = {'mode': ('lockstep' if self.loop is None else 'realtime')
                  + (', running' if self.start_ns is not None or self.loop is None
                     else ', holding the first pose'),
                  'published': self.published, 'duration_s': self.trajectory.duration}
        if self.loop is not None:
            values.update(self.loop.stats.summary())
        return values

    def close(self):
        if self.loop is not None:
            self.loop.stop()


def main(args=None):
    return run_node(TrajectoryPublisher, args)


if __name__ == '__main__':
    raise SystemExit(main())

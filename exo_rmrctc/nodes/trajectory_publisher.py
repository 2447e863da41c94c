"""trajectory_publisher: the reference (position, velocity, acceleration) on /exo/reference.

The reference is published at the reference model's rate (the controller's: 100 Hz, or every
base period for mrctc and ctc), so that each model tick takes the sample of its own time.
Real time: an absolute-deadline loop at that period; the scenario holds its first pose until
~/start is called, then runs once and holds its last pose. Lockstep: at each /clock message
(every clock_ratio steps), the samples of the model ticks of the clock period it starts, in
order (the scenario starts at sim time 0). Published as serialized bytes.
"""
import threading
import time

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.run_setup import trajectory_from
from exo_rmrctc.core.safety.health import periods_status
from exo_rmrctc.core.safety.health import Recent
from exo_rmrctc.core.safety.health import started_status
from exo_rmrctc.core.safety.health import worst
from exo_rmrctc.io import cdr
from exo_rmrctc.io import node_table
from exo_rmrctc.io import topics
from exo_rmrctc.ros.diagnostics import Diagnostics
from exo_rmrctc.ros.input_thread import InputThread
from exo_rmrctc.ros.local_bus import BusPublisher
from exo_rmrctc.ros.parameters import declare_parameters
from exo_rmrctc.ros.qos import qos_profile
from exo_rmrctc.ros.run import run_node
from exo_rmrctc.ros.scheduling import DeadlineLoop

# below the model node and the 1 kHz loops, above everything else
PRIORITY_BELOW = 10


class TrajectoryPublisher(Node):
    SPEC = node_table.node('trajectory_publisher')

    def __init__(self):
        super().__init__(self.SPEC.name)
        p = self.params = declare_parameters(self, 'trajectory_publisher')
        self.trajectory = trajectory_from(p)      # validates the range of motion at load
        self.codec = topics.by_name(topics.REFERENCE).codec(len(p['joints']))
        self.started = threading.Event()
        self.start_ns = None
        self.published = 0
        qos = qos_profile(topics.REFERENCE)
        self.pub = BusPublisher(self, Float64MultiArray, topics.REFERENCE, qos)
        self.create_service(Trigger, '~/start', self.on_start)
        self.loop = self.inputs = None
        self.schedule = schedule_from(p)
        if self.schedule.publishes_clock:
            # sim time: the scenario runs from the plant's first step, at each /clock
            self.started.set()
            self.inputs = InputThread(self)
            self.inputs.add(Clock, topics.CLOCK, self.on_clock, qos)
            self.inputs.start()
        else:
            self.loop = DeadlineLoop(self.schedule.grid.period_ns * 1e-9, self.cycle,
                                     priority=max(0, p['realtime_priority'] - PRIORITY_BELOW)
                                     if p['realtime_priority'] else 0,
                                     name='trajectory')
            self.loop.start()
        self.recent = Recent()
        Diagnostics(self, self.diagnostics, self.status)

    def on_start(self, _request, response):
        if not self.started.is_set():
            self.start_ns = time.time_ns()
            self.started.set()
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
        self.pub.publish(self.codec.encode(stamp_ns * 1e-9, {'position': q, 'velocity': qd,
                                                             'acceleration': qdd}))
        self.published += 1

    def cycle(self, _k):
        stamp = time.time_ns()
        self.publish(stamp, (stamp - self.start_ns) * 1e-9 if self.started.is_set() else None)

    def on_clock(self, data):
        for stamp in self.schedule.reference_ticks_ns(cdr.decode_clock(data)):
            self.publish(stamp, stamp * 1e-9)

    def status(self):
        own = started_status(self.started.is_set(), '~/start (holding the first pose)')
        if self.loop is None:
            return own
        return worst(own, periods_status(self.loop.stats, self.recent))

    def diagnostics(self):
        values = {'mode': self.schedule.name
                  + (', running' if self.started.is_set() else ', holding the first pose'),
                  'published': self.published, 'duration_s': self.trajectory.duration}
        if self.loop is not None:
            values.update(self.loop.stats.summary())
        return values

    def close(self):
        if self.loop is not None:
            self.loop.stop()
        if self.inputs is not None:
            self.inputs.close()


def main(args=None):
    return run_node(TrajectoryPublisher, args)


if __name__ == '__main__':
    raise SystemExit(main())

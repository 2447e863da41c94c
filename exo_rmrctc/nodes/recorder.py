"""recorder: every topic of the contract into an MCAP bag, as rosbag2 would record it.

Subscribes with raw=True and stores the CDR bytes as received (no deserialisation), log
time = the node clock at receipt (sim time in lockstep). SIGINT and SIGTERM finalise the file
(rclpy turns both into a clean shutdown); after SIGKILL the bag reads back up to the last
complete chunk (docs/bags.md).
"""
import importlib

from rclpy.node import Node

from exo_rmrctc.io.bag import BagWriter
from exo_rmrctc.io.topics import qos_yaml
from exo_rmrctc.io.topics import TOPICS
from exo_rmrctc.nodes.common import declare_parameters
from exo_rmrctc.nodes.common import ESTOP_QOS
from exo_rmrctc.nodes.common import Diagnostics
from exo_rmrctc.nodes.common import now_ns
from exo_rmrctc.nodes.common import QOS
from exo_rmrctc.nodes.common import run_node
from exo_rmrctc.nodes.common import set_realtime_priority
from exo_rmrctc.nodes.input_thread import InputThread


def message_class(type_name):
    pkg, _msg, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


class Recorder(Node):

    def __init__(self):
        super().__init__('recorder')
        p = self.params = declare_parameters(self, 'recorder', shared=False)
        if not p['path']:
            raise ValueError("parameter path: required (path: '')")
        known = {t.name: t.type for t in TOPICS}
        topics = p['topics'] or list(known)
        unknown = [t for t in topics if t not in known]
        if unknown:
            raise ValueError(f'parameter topics: not in the contract ({unknown[0]!r})')
        self.bag = BagWriter(p['path'], chunk_size=p['chunk_size_kib'] * 1024,
                             compression=p['compression'])
        self.bag.add_metadata('exo_rmrctc_recording', {'clock': 'sim' if self.get_parameter(
            'use_sim_time').value else 'wall'})
        self.counts = dict.fromkeys(topics, 0)
        # In lockstep, starved by the SCHED_FIFO control threads, it fell behind by more than
        # the writers' history and lost messages; the launcher then gives it a priority.
        self.inputs = InputThread(self, p['realtime_priority'])
        for topic in topics:
            latched = topic == '/exo/estop'
            self.bag.add_topic(topic, known[topic], qos_yaml(depth=1, durability=1)
                               if latched else qos_yaml())
            self.inputs.add(message_class(known[topic]), topic,
                            lambda data, t=topic: self.on_message(t, data),
                            ESTOP_QOS if latched else QOS, raw=True)
        self.scheduling = set_realtime_priority(p['realtime_priority'])
        Diagnostics(self, self.diagnostics)
        self.inputs.start()
        self.get_logger().info(f'recording {len(topics)} topics to {p["path"]} '
                               f'({self.scheduling})')

    def on_message(self, topic, data):
        if not self.bag.closed:
            self.bag.write(topic, data, now_ns(self))
            self.counts[topic] += 1

    def diagnostics(self):
        values = {'mode': 'recording' if not self.bag.closed else 'closed',
                  'path': self.params['path'], 'scheduling': self.scheduling}
        values.update({f'messages {t}': n for t, n in self.counts.items()})
        return values

    def close(self):
        self.inputs.close()            # no message arrives after the file is finalised
        self.bag.close()


def main(args=None):
    return run_node(Recorder, args)


if __name__ == '__main__':
    raise SystemExit(main())

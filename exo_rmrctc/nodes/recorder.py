"""recorder: every topic of the contract into an MCAP bag, as rosbag2 would record it.

Takes the CDR bytes as received (no deserialisation), in batches (batch_s): a round's
messages are written in the order they arrived, with log time = their receive time (wall
clock), or in lockstep the latest recorded /clock before them. It never loses
data silently: rmw's publication sequence numbers show every message a publisher sent that
did not arrive, counted per topic in /diagnostics and in the bag's `exo_rmrctc_recording`
metadata, which the report turns into each topic's coverage. From /robot_description and
/joint_states it also writes /tf_static and /tf (tf_rate_hz), as robot_state_publisher would
publish them, so that a viewer draws the leg from the bag alone. SIGINT and SIGTERM finalise the
file (rclpy turns both into a clean shutdown), after the messages still queued have been
written; after SIGKILL the bag reads back up to the last complete chunk (docs/bags.md). A write
that fails (a full disk, a lost mount, a folder gone read-only) stops the recording at once:
the status turns to ERROR naming the file and the error, the file is left as it is (it reads
back up to its last complete chunk), and what arrives after is counted, not kept; the graph's
control does not depend on it.
"""
from rclpy.node import Node

from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.params import SCHEDULE
from exo_rmrctc.core.safety import checks
from exo_rmrctc.core.safety.health import ERROR
from exo_rmrctc.core.safety.health import Recent
from exo_rmrctc.core.safety.health import recording_status
from exo_rmrctc.core.safety.health import Status
from exo_rmrctc.io import cdr
from exo_rmrctc.io import node_table
from exo_rmrctc.io import topics as contract
from exo_rmrctc.io.mcap_ros2 import BagWriter
from exo_rmrctc.io.run_bag import RUN_META
from exo_rmrctc.io.tf import JointStateTf
from exo_rmrctc.io.topics import TOPICS
from exo_rmrctc.ros.diagnostics import Diagnostics
from exo_rmrctc.ros.input_thread import InputThread
from exo_rmrctc.ros.messages import message_class
from exo_rmrctc.ros.parameters import declare_parameters
from exo_rmrctc.ros.qos import recorder_profile
from exo_rmrctc.ros.run import run_node


class TopicCount:
    """Messages received on one topic, and those its publisher sent that never arrived
    (gaps in rmw's publication sequence numbers). With several publishers on the topic the
    numbers interleave, and the gaps are not counted (lost = None). add(sequence, skipped):
    a message, after `skipped` that arrived and were passed over on purpose (a thinned
    subscription): received, and not in the gap."""

    def __init__(self):
        self.received = 0
        self.lost = 0
        self._last = None

    def add(self, sequence, skipped=0):
        self.received += 1 + skipped
        if sequence is None or self.lost is None:
            return
        if self._last is not None:
            if sequence <= self._last:
                self.lost = None            # a second publisher
                return
            self.lost += sequence - self._last - 1 - skipped
        self._last = sequence


class Recorder(Node):
    SPEC = node_table.node('recorder')

    def __init__(self):
        super().__init__(self.SPEC.name)
        p = self.params = declare_parameters(self, self.SPEC.name, shared=SCHEDULE)
        known = {t.name: t.type for t in TOPICS}
        topics = p['topics'] or list(known)
        unknown = [t for t in topics if t not in known]
        if unknown:
            raise ValueError(f'parameter topics: not in the contract ({unknown[0]!r})')
        # the schedule's clock: in lockstep every message is logged at the latest recorded
        # /clock before it, as rosbag2 does with use_sim_time, without a clock subscription
        # of its own; in real time at its receive time
        self.clock = schedule_from(p).recording_clock
        self.bag = self.open_sink(p)
        self.sim_ns = 0
        self.log_time = {'sim': lambda _received: self.sim_ns,
                         'wall': lambda received: received}[self.clock]
        self.counts = {t: TopicCount() for t in topics}
        self.batch = []
        self.write_error = ''          # why writing stopped: '' while the bag is written
        self.not_written = 0           # messages that came after that
        self.tf_rate = p['tf_rate_hz']
        self.transforms = None         # JointStateTf, once /robot_description has arrived
        self.state_codec = None        # the description's joints, in its order
        self.inputs = InputThread(self, p['realtime_priority'], batch_s=p['batch_s'],
                                  after_round=self.flush)
        for topic in topics:
            self.bag.add_topic(topic, known[topic], contract.offered_qos_yaml(topic))
            self.inputs.add(message_class(known[topic]), topic,
                            lambda data, info, t=topic: self.on_message(t, data, info),
                            recorder_profile(topic),
                            info=True, keep=self.keep(topic))
        self.recent = Recent()
        Diagnostics(self, self.diagnostics, self.status)
        self.inputs.start()
        self.get_logger().info(f'{self.sink_values()["mode"]} {len(topics)} topics to '
                               f'{self.sink_where()} '
                               f'({self.inputs.scheduling})')

    def open_sink(self, p):
        """Where the messages go: the MCAP bag of `path`."""
        if not p['path']:
            raise ValueError("parameter path: required (path: '')")
        bag = BagWriter(p['path'], chunk_size=p['chunk_size_kib'] * 1024,
                        compression=p['compression'],
                        custom_data={'exo_rmrctc_clock': self.clock})
        # written now, for a bag whose recorder is killed; close() adds the counts
        bag.add_metadata('exo_rmrctc_recording', {'clock': self.clock})
        if p['run_meta']:
            bag.add_metadata(RUN_META, {'meta': p['run_meta']})
        return bag

    def keep(self, _topic):
        """The thinning of a topic's subscription (InputThread.add): none, a bag takes
        everything."""
        return None

    def sink_where(self):
        return self.params['path']

    def sink_values(self):
        mode = 'failed' if self.write_error else 'recording' if not self.bag.closed else 'closed'
        return {'mode': mode, 'path': self.params['path'], 'not_written': self.not_written}

    def on_message(self, topic, data, info):
        self.batch.append((info['received_timestamp'], info.get('source_timestamp'), topic,
                           data))
        self.counts[topic].add(info.get('publication_sequence_number'),
                               info.get('skipped', 0))

    def flush(self):
        """Write the round's messages in the order they arrived; on a failed write, stop."""
        batch, self.batch = sorted(self.batch, key=lambda m: m[0]), []
        if self.write_error:
            self.not_written += len(batch)
            return
        if self.bag.closed:
            return
        try:
            for received, sent, topic, data in batch:
                if topic == contract.CLOCK:
                    self.sim_ns = cdr.decode_clock(data)
                log_ns = self.log_time(received)
                self.bag.write(topic, data, log_ns, sent or log_ns)
                if topic == contract.ROBOT_DESCRIPTION:
                    self.describe(data, log_ns)
                elif topic == contract.JOINT_STATES and self.transforms is not None:
                    self.write_tf(data, log_ns)
        except OSError as exc:
            self.stop_writing(exc)

    def stop_writing(self, exc):
        """A write failed: say so once, leave the file as it is, take nothing more."""
        self.write_error = f'{self.params["path"]}: {exc.strerror or exc}'
        self.bag.abandon()
        self.get_logger().error(f'writing stopped: {self.write_error}; the bag reads back up '
                                'to its last complete chunk (`exo-rmrctc recover` rewrites '
                                'it whole)')

    def describe(self, data, log_ns):
        """A robot description arrived: /tf_static now, /tf from the next states on."""
        if self.tf_rate <= 0.0:
            return
        try:
            self.transforms = JointStateTf(cdr.decode_string(data), self.tf_rate)
        except (*cdr.MALFORMED, KeyError, AttributeError) as exc:
            self.get_logger().error(f'/robot_description is not a URDF; no /tf recorded '
                                    f'({exc})')
            self.transforms = None
            return
        self.state_codec = contract.joint_state_codec(self.transforms.tree.joint_names)
        for topic in (contract.TF_STATIC, contract.TF):
            self.bag.add_topic(topic, contract.by_name(topic).type,
                               contract.offered_qos_yaml(topic))
        self.bag.write(contract.TF_STATIC, self.transforms.static_message(log_ns), log_ns)

    def write_tf(self, data, log_ns):
        """/tf for a recorded state, at tf_rate_hz, from states the joint controller would
        accept (garbage in the bag must not draw, nor hold back the next transforms)."""
        try:
            if not self.transforms.due(cdr.decode_clock(data)):   # the header's stamp
                return
            stamp, names, pos, vel, _eff = self.state_codec.decode(data)
        except cdr.MALFORMED:
            return
        if names is None:
            names = self.state_codec.names
        if checks.check_values(len(names), pos, vel, stamp, None, stamp, 0) is not None:
            return
        message = self.transforms.message(stamp, names, pos)
        if message is not None:
            self.bag.write(contract.TF, message, log_ns)

    def summary(self):
        return {f'{kind} {t}': ('n/a (several publishers)' if getattr(c, kind) is None
                                else getattr(c, kind))
                for t, c in self.counts.items() for kind in ('received', 'lost')}

    def status(self):
        if self.write_error:
            return Status(ERROR, f'writing stopped: {self.write_error}')
        lost = sum(c.lost or 0 for c in self.counts.values())
        return recording_status(sum(c.received for c in self.counts.values()),
                                self.recent.since('lost', lost))

    def diagnostics(self):
        return {**self.sink_values(), 'input_scheduling': self.inputs.scheduling,
                **self.summary()}

    def close(self):
        # what the publishers sent before they stopped is recorded; nothing arrives after the
        # file is finalised
        self.inputs.close(drain=True)
        self.flush()
        try:
            if not self.bag.closed:
                self.bag.add_metadata('exo_rmrctc_recording', {'clock': self.clock,
                                                               **self.summary()})
            self.bag.close()
        except OSError as exc:
            self.stop_writing(exc)


def main(args=None):
    return run_node(Recorder, args)


if __name__ == '__main__':
    raise SystemExit(main())

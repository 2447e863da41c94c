"""player: republishes a bag with its original timing (rate factor, topic selection, loop).

A torn or corrupted bag plays what it holds, with a warning and a WARN status naming its
damage (io/bag_reader.py); a message that does not decode where it must be restamped is
skipped and counted; anything else that stops the playing thread turns the status to ERROR,
naming it.

Messages go out as the stored CDR bytes. With `restamp` (default) the JointState and /tf
header stamps and the data[0] stamps of the labelled arrays are shifted to the time of
playing, so that e.g. the joint controller can be driven from a recorded model output, and
Foxglove sees an old run as live. A topic whose message type is not installed (tf2_msgs in a
plain virtual environment) is left out, with a warning.
"""
import threading
import time

from rclpy.node import Node

from exo_rmrctc.core.safety.health import ERROR
from exo_rmrctc.core.safety.health import OK
from exo_rmrctc.core.safety.health import Status
from exo_rmrctc.core.safety.health import WARN
from exo_rmrctc.io import cdr
from exo_rmrctc.io import node_table
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_bag import LOG_OFFSET
from exo_rmrctc.io.run_bag import run_metadata
from exo_rmrctc.ros.diagnostics import Diagnostics
from exo_rmrctc.ros.messages import message_class
from exo_rmrctc.ros.parameters import declare_parameters
from exo_rmrctc.ros.qos import qos_profile
from exo_rmrctc.ros.run import run_node

MATCH_SETTLE_S = 1.0


def restamped(type_name, data, shift_ns):
    """The message with its time stamp moved by shift_ns (unchanged if it carries none)."""
    if type_name == cdr.JOINT_STATE:
        stamp, frame_id, names, pos, vel, eff = cdr.decode_joint_state(data, with_frame_id=True)
        return cdr.encode_joint_state(stamp + shift_ns, names, pos, vel, eff, frame_id=frame_id)
    if type_name == cdr.TF_MESSAGE:
        return cdr.encode_tf_message([(stamp + shift_ns, *rest)
                                      for stamp, *rest in cdr.decode_tf_message(data)])
    if type_name == cdr.FLOAT64_MULTI_ARRAY:
        dims, offset, values = cdr.decode_float64_multi_array(data)
        if offset == 1 and values.size:
            values = values.copy()
            values[0] = (int(round(values[0] * 1e9)) + shift_ns) * 1e-9
            return cdr.encode_float64_multi_array(values, dims, offset)
    return data


class Player(Node):
    SPEC = node_table.node('player')

    def __init__(self):
        super().__init__(self.SPEC.name)
        p = self.params = declare_parameters(self, 'player', shared=False)
        if not p['path']:
            raise ValueError("parameter path: required (path: '')")
        wanted = set(p['topics'])
        damage = []
        messages = [m for m in read_messages(p['path'], damage=damage)
                    if not wanted or m[0] in wanted]
        self.damage = damage[0].line()
        # offline bags are logged on the wall clock from the run's start, their stamps on
        # the simulation's from 0: the restamp shift adds what lies between
        self.log_offset = int(run_metadata(p['path'])[1].get(LOG_OFFSET, 0))
        if self.damage:
            self.get_logger().warning(f'{self.damage}; playing what it holds')
        self.pubs = {}
        missing = set()
        for topic, type_name, *_ in messages:
            if topic in self.pubs or topic in missing:
                continue
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError, ValueError):
                missing.add(topic)
                self.get_logger().warning(f'{topic}: {type_name} is not installed here; '
                                          'not played')
                continue
            self.pubs[topic] = self.create_publisher(cls, topic, qos_profile(topic))
        self.messages = [m for m in messages if m[0] in self.pubs]
        if not self.messages:
            raise ValueError(f'parameter path: no messages to play in {p["path"]}')
        self.played = 0
        self.loops = 0
        self.malformed = 0
        self.done = False
        self.failed = ''
        self.stop_event = threading.Event()
        self.thread = threading.Thread(target=self.play, daemon=True)
        self.thread.start()
        Diagnostics(self, lambda: {'mode': 'failed' if self.failed else 'done' if self.done
                                   else 'playing',
                                   'played': self.played, 'loops': self.loops,
                                   'malformed_skipped': self.malformed,
                                   'messages_in_bag': len(self.messages)},
                    self.status)

    def status(self):
        """ERROR once the playing thread died (naming why); WARN for a damaged bag or skipped
        messages; else OK."""
        if self.failed:
            return Status(ERROR, f'playing stopped: {self.failed}')
        if self.damage or self.malformed:
            skipped = f'{self.malformed} malformed messages skipped' if self.malformed else ''
            return Status(WARN, '; '.join(x for x in (self.damage, skipped) if x))
        return Status(OK, '')

    def play(self):
        try:
            self._play()
        except Exception as exc:       # noqa: BLE001 - the thread's death, reported, not lost
            self.failed = f'{type(exc).__name__}: {exc}'
            self.get_logger().error(f'playing stopped: {self.failed}')

    def _play(self):
        p = self.params
        # wait (at most start_delay_s) until every topic has a subscriber, then give the DDS
        # matching a moment: the writer sees a reader before the reader has matched the
        # writer, and a volatile reader drops what comes before
        end = time.monotonic() + p['start_delay_s']
        while time.monotonic() < end and not all(pub.get_subscription_count() > 0
                                                 for pub in self.pubs.values()):
            if self.stop_event.wait(0.05):
                return
        if self.stop_event.wait(min(MATCH_SETTLE_S, p['start_delay_s'])):
            return
        first_log = self.messages[0][2]
        while not self.stop_event.is_set():
            start_wall = time.monotonic()
            shift = time.time_ns() - first_log + self.log_offset
            for topic, type_name, log_ns, _pub_ns, data in self.messages:
                due = start_wall + (log_ns - first_log) * 1e-9 / p['rate']
                delay = due - time.monotonic()
                if delay > 0 and self.stop_event.wait(delay):
                    return
                if p['restamp']:
                    try:
                        data = restamped(type_name, data, int(shift + (log_ns - first_log)
                                                              * (1.0 / p['rate'] - 1.0)))
                    except cdr.MALFORMED:
                        self.malformed += 1
                        continue
                self.pubs[topic].publish(data)
                self.played += 1
            self.loops += 1
            if not p['loop']:
                break
        self.done = True

    def close(self):
        self.stop_event.set()


def main(args=None):
    return run_node(Player, args)


if __name__ == '__main__':
    raise SystemExit(main())

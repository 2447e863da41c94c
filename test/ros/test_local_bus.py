"""The container's bus (ros/local_bus.py): delivery, loss accounting, outside publishers,
and, through rclpy, the graph entries and the DDS copy for outside subscribers."""
import time

import pytest

from exo_rmrctc.nodes.recorder import TopicCount
from exo_rmrctc.ros.local_bus import LocalBus


def test_the_bus_delivers_in_order_numbered_and_only_on_its_topics():
    bus = LocalBus(['/joint_states'])
    assert bus.serves('/joint_states') and not bus.serves('/exo/reference')
    woken = []
    a = bus.subscribe('/joint_states', 10, wake=lambda: woken.append('a'))
    b = bus.subscribe('/joint_states', 10)
    for i in range(3):
        bus.deliver('/joint_states', bytes([i]), i + 1)
    assert woken == ['a'] * 3
    for sub in (a, b):
        got = [sub.take() for _ in range(4)]
        assert [g[0] for g in got[:3]] == [b'\x00', b'\x01', b'\x02'] and got[3] is None
        assert [g[1]['publication_sequence_number'] for g in got[:3]] == [1, 2, 3]
        assert all(g[1]['received_timestamp'] > 0 for g in got[:3])
    b.destroy()
    bus.deliver('/joint_states', b'x', 4)
    assert a.take()[0] == b'x' and b.take() is None      # b left the route


def test_a_full_queue_drops_the_oldest_and_the_recorder_counts_them():
    bus = LocalBus(['/joint_states'])
    sub = bus.subscribe('/joint_states', 5)
    for i in range(1, 9):                # 8 published into a queue 5 deep
        bus.deliver('/joint_states', b's', i)
    count = TopicCount()
    while (taken := sub.take()) is not None:
        count.add(taken[1]['publication_sequence_number'])
    assert (count.received, count.lost) == (5, 0)       # the loss is before the first ...
    bus.deliver('/joint_states', b's', 9)
    for i in range(10, 20):
        bus.deliver('/joint_states', b's', i)
    while (taken := sub.take()) is not None:
        count.add(taken[1]['publication_sequence_number'])
    assert (count.received, count.lost) == (10, 6)      # ... and counted after it: 9-14


def test_a_thinned_subscription_queues_only_what_it_keeps_and_counts_the_rest_received():
    # a live view keeps one message in four; the others are never queued nor woken for, and
    # the count of the recorder's kind holds them received, not lost. A kept message lost in
    # the queue is lost, and so are those passed over before it: their count went with it.
    bus = LocalBus(['/joint_states'])
    woken = []
    offered = iter(range(10 ** 6))
    sub = bus.subscribe('/joint_states', 2, wake=lambda: woken.append(1),
                        keep=lambda _ns: next(offered) % 4 == 0)
    for i in range(1, 13):
        bus.deliver('/joint_states', bytes([i]), i)
    assert len(woken) == 3
    count = TopicCount()
    taken = [sub.take() for _ in range(3)]
    assert [t[0] for t in taken[:2]] == [b'\x05', b'\x09'] and taken[2] is None
    assert [t[1]['skipped'] for t in taken[:2]] == [3, 3]
    for _data, info in taken[:2]:
        count.add(info['publication_sequence_number'], info['skipped'])
    assert (count.received, count.lost) == (8, 0)       # 2-9: 1 fell out before the first
    for i in range(13, 30):                              # kept: 13, 17, 21, 25, 29
        bus.deliver('/joint_states', bytes([i]), i)
    while (got := sub.take()) is not None:              # the queue holds 25 and 29
        count.add(got[1]['publication_sequence_number'], got[1]['skipped'])
    # 10-21 lost: 13, 17 and 21 overwritten, with the 3 passed over before each
    assert [count.received, count.lost] == [8 + 3 + 1 + 3 + 1, 12]


def test_a_thinned_dds_subscription_takes_past_what_it_does_not_keep():
    from exo_rmrctc.ros.input_thread import ThinnedSubscription

    def message(i):
        return bytes([i]), {'received_timestamp': i * 1_000_000}

    class Raw:
        handle, topic, depth = object(), '/joint_states', 10
        queue = [message(i) for i in range(8)]

        def take(self):
            return self.queue.pop(0) if self.queue else None

    raw = Raw()
    thinned = ThinnedSubscription(raw, keep=lambda ns: ns % 3_000_000 == 0)
    got = [thinned.take() for _ in range(4)]
    assert [(g[0], g[1]['skipped']) for g in got[:3]] == [(b'\x00', 0), (b'\x03', 2),
                                                            (b'\x06', 2)]
    assert got[3] is None                   # 7 passed over, and nothing kept after it yet
    raw.queue += [message(8), message(9)]
    assert thinned.take() == (b'\t', {'received_timestamp': 9_000_000, 'skipped': 2})


def test_an_outside_publisher_is_reported_once_per_topic_that_has_subscribers():
    bus = LocalBus(['/joint_states', '/exo/reference'])
    bus.add_publisher('/joint_states')
    bus.add_publisher('/exo/reference')
    bus.subscribe('/joint_states', 10)
    graph = {'/joint_states': 1, '/exo/reference': 2}
    assert bus.check_outside(graph.get) == []           # only its own publisher
    graph['/joint_states'] = 2
    assert bus.check_outside(graph.get) == ['/joint_states']
    assert bus.check_outside(graph.get) == []           # reported once
    assert bus.unheard == {'/joint_states'}            # /exo/reference: nobody here hears it


def test_in_a_container_the_bus_carries_the_topic_and_dds_only_outside(ros_env):
    import rclpy
    from sensor_msgs.msg import JointState

    from exo_rmrctc.io import cdr
    from exo_rmrctc.io.topics import JOINT_STATES
    from exo_rmrctc.ros import local_bus
    from exo_rmrctc.ros.input_thread import InputThread
    from exo_rmrctc.ros.qos import qos_profile
    from exo_rmrctc.ros.rclpy_private import RawSubscription
    QOS = qos_profile(JOINT_STATES)
    rclpy.init()
    local_bus.install(['/joint_states'])
    try:
        sender = rclpy.create_node('bus_sender')
        receiver = rclpy.create_node('bus_receiver')
        pub = local_bus.BusPublisher(sender, JointState, '/joint_states', QOS)
        got = []
        inputs = InputThread(receiver)
        inputs.add(JointState, '/joint_states', lambda data, info: got.append(
            (cdr.decode_clock(data), info['publication_sequence_number'])), QOS, info=True)
        inputs.start()
        # the receiver is in the graph as the topic's subscriber, and DDS delivers nothing
        # to that entry: the writer has no matched reader
        subscribers = sender.get_subscriptions_info_by_topic('/joint_states')
        assert [s.node_name for s in subscribers] == ['bus_receiver']
        time.sleep(0.5)
        assert pub.dds.get_subscription_count() == 0 and pub.outside == 0
        data = [cdr.encode_joint_state(i, ['a'], [0.0], [0.0], [0.0]) for i in range(1, 101)]
        for d in data[:50]:
            pub.publish(d)
        # an outside subscriber (here: a plain DDS one) gets the rest over DDS
        outside = RawSubscription(sender, JointState, '/joint_states', QOS)
        end = time.monotonic() + 10
        while time.monotonic() < end and not pub.dds.get_subscription_count():
            time.sleep(0.05)
        time.sleep(local_bus.COUNT_EVERY_S)      # the publisher's next count sees it
        for d in data[50:]:
            pub.publish(d)
        end = time.monotonic() + 10
        while time.monotonic() < end and len(got) < 100:
            time.sleep(0.01)
        assert got == [(i, i) for i in range(1, 101)]       # each once, in order, numbered
        heard = []
        end = time.monotonic() + 10
        while time.monotonic() < end and len(heard) < 50:
            taken = outside.take()
            if taken is None:
                time.sleep(0.01)
            else:
                heard.append(taken[0])
        assert heard == data[50:]
        # a second publisher outside the bus: the container reports it
        bus = local_bus.current()
        assert bus.check_outside(receiver.count_publishers) == []
        stray = receiver.create_publisher(JointState, '/joint_states', QOS)
        end = time.monotonic() + 10
        while time.monotonic() < end and receiver.count_publishers('/joint_states') < 2:
            time.sleep(0.05)
        assert bus.check_outside(receiver.count_publishers) == ['/joint_states']
        receiver.destroy_publisher(stray)
        inputs.close()
        outside.destroy()
    finally:
        local_bus.uninstall()
        rclpy.try_shutdown()


@pytest.mark.parametrize('on_bus', [False, True])
def test_a_publisher_goes_quiet_on_dds_once_the_context_has_shut_down(ros_env, on_bus):
    # A node's loop runs on until the node closes, after SIGINT has shut the context down:
    # its publishes must not raise then (the log filled with one error per cycle), but
    # must while the context is up.
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from sensor_msgs.msg import JointState

    from exo_rmrctc.io import cdr
    from exo_rmrctc.io.topics import JOINT_STATES
    from exo_rmrctc.ros import local_bus
    from exo_rmrctc.ros.qos import qos_profile
    from exo_rmrctc.ros.rclpy_private import RawSubscription
    QOS = qos_profile(JOINT_STATES)
    rclpy.init()
    if on_bus:
        local_bus.install(['/joint_states'])
    try:
        node = rclpy.create_node('quiet_sender')
        pub = local_bus.BusPublisher(node, JointState, '/joint_states', QOS)
        taken = local_bus.current().subscribe('/joint_states', 10) if on_bus else None
        outside = RawSubscription(node, JointState, '/joint_states', QOS)
        end = time.monotonic() + 10
        while time.monotonic() < end and not pub.dds.get_subscription_count():
            time.sleep(0.05)
        time.sleep(local_bus.COUNT_EVERY_S)
        data = cdr.encode_joint_state(1, ['a'], [0.0], [0.0], [0.0])
        pub.publish(data)
        assert pub.outside == (1 if on_bus else 0)     # counted on the bus path only

        class Failing:                  # the middleware failing while the context is up
            def publish(self, _data):
                raise _rclpy.RCLError('failed')
        dds, pub.dds = pub.dds, Failing()
        with pytest.raises(_rclpy.RCLError):
            pub.publish(data)
        pub.dds = dds
        rclpy.shutdown()
        time.sleep(local_bus.COUNT_EVERY_S)       # the next publish counts again, and fails
        pub.publish(data)
        pub.publish(data)
        assert pub.outside == 0
        if on_bus:                                # the bus still carries them
            assert [taken.take()[0] for _ in range(4)] == [data] * 4
        outside.destroy()
    finally:
        local_bus.uninstall()
        rclpy.try_shutdown()


@pytest.mark.parametrize('remapped', [False, True])
def test_a_name_remapped_off_the_contract_goes_through_dds(ros_env, remapped):
    import rclpy
    from sensor_msgs.msg import JointState

    from exo_rmrctc.io.topics import JOINT_STATES
    from exo_rmrctc.ros import local_bus
    from exo_rmrctc.ros.input_thread import subscribe_raw
    from exo_rmrctc.ros.qos import qos_profile
    QOS = qos_profile(JOINT_STATES)
    rclpy.init(args=['x', '--ros-args', '-r', '/joint_states:=/other/joint_states']
               if remapped else None)
    local_bus.install(['/joint_states'])
    try:
        node = rclpy.create_node('bus_remap')
        pub = local_bus.BusPublisher(node, JointState, '/joint_states', QOS)
        sub = subscribe_raw(node, JointState, '/joint_states', QOS)
        assert (pub.bus is None) == remapped
        assert isinstance(sub, local_bus.LocalSubscription) != remapped
        sub.destroy()
    finally:
        local_bus.uninstall()
        rclpy.try_shutdown()

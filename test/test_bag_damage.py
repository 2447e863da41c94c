"""Damaged bags through every command that opens one: generated damage (truncation, bit flips,
overwritten spans, garbage behind the end, a mislabelled schema) on real bags, each command
run in-process. Whatever the damage: no traceback, no hang, an exit code of 0, 1 or 2; a
damaged bag is said to be so in one line before any figure, and exits 0 only where the
command is asked for what it holds (--partial) or exists to recover it."""
import contextlib
import io
import random
import signal

from hypothesis import given
from hypothesis import HealthCheck
from hypothesis import settings
from hypothesis import strategies as st
import numpy as np
import pytest

from exo_rmrctc.cli import main
from exo_rmrctc.io import cdr
from exo_rmrctc.io.bag_reader import BagReader
from exo_rmrctc.io.bag_reader import scan
from exo_rmrctc.io.mcap_ros2 import BagWriter
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.topics import COMMANDS
from exo_rmrctc.io.topics import JOINT_STATES

pytestmark = pytest.mark.slow

SETTINGS = settings(max_examples=30, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])
# s: a command on a bag of a second that has not answered in this long hangs
HANG_S = 120
# the commands that open a bag, with what each is given besides it
COMMANDS_OF = ('report', 'report --partial', 'recover', 'view --still', 'view',
               'simulate --delay-from')


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """{'offline': an offline run's bag, 'realtime': a real-time one's states and commands}."""
    from exo_rmrctc.core.params import load_config
    from exo_rmrctc.core.run_setup import build_setup
    from exo_rmrctc.core.run_setup import plant_description
    from exo_rmrctc.core.simulator import simulate
    from exo_rmrctc.io.run_bag import write_run
    root = tmp_path_factory.mktemp('bags')
    setup = build_setup(load_config())
    write_run(simulate(setup, 'rmrctc', duration=1.0), root / 'offline.mcap',
              robot_description=plant_description(setup))
    _real_time_bag(root / 'realtime.mcap', 1000)
    return {'offline': root / 'offline.mcap', 'realtime': root / 'realtime.mcap'}


def _real_time_bag(path, cycles):
    """States every ms, each answered by a command 0.3 ms later, logged as a recorder on the
    wall clock does (small chunks, so that damage meets several)."""
    names = ['hip_abduction', 'hip_flexion', 'hip_rotation', 'knee_flexion', 'knee_rotation',
             'ankle_dorsiflexion', 'ankle_pronation']
    t0 = 1_800_000_000_000_000_000
    with BagWriter(path, chunk_size=8 * 1024) as bag:
        bag.add_topic(JOINT_STATES, 'sensor_msgs/msg/JointState')
        bag.add_topic(COMMANDS, 'std_msgs/msg/Float64MultiArray')
        bag.add_metadata('exo_rmrctc_recording', {'clock': 'wall'})
        for k in range(cycles):
            stamp = t0 + k * 1_000_000
            bag.write(JOINT_STATES, cdr.encode_joint_state(stamp, names, [0.0] * 7, [0.0] * 7,
                                                           [0.0] * 7), stamp + 50_000, stamp)
            bag.write(COMMANDS, cdr.encode_float64_multi_array([0.0] * 7),
                      stamp + 350_000, stamp + 300_000)


def _mislabelled(source, path):
    """The bag with /joint_states recorded under another type's schema."""
    with BagWriter(path) as bag:
        seen = set()
        for topic, type_name, log_ns, pub_ns, data in read_messages(source):
            if topic not in seen:
                seen.add(topic)
                bag.add_topic(topic, 'std_msgs/msg/Float64MultiArray' if topic == JOINT_STATES
                              else type_name)
            bag.write(topic, data, log_ns, pub_ns)
    return path


DAMAGE = st.one_of(
    st.tuples(st.just('truncate'), st.floats(0.0, 1.0)),
    st.tuples(st.just('flip'), st.integers(1, 200), st.integers(0, 2 ** 32)),
    st.tuples(st.just('overwrite'), st.floats(0.0, 1.0), st.integers(1, 4096),
              st.integers(0, 2 ** 32)),
    st.tuples(st.just('append'), st.binary(min_size=1, max_size=512)),
    st.tuples(st.just('mislabel')))


def _damaged(source, damage, path):
    data = bytearray(source.read_bytes())
    kind, *how = damage
    rng = random.Random(how[-1] if kind in ('flip', 'overwrite') else 0)
    if kind == 'truncate':
        data = data[:int(len(data) * how[0])]
    elif kind == 'flip':
        for _ in range(how[0]):
            i = rng.randrange(8, len(data))
            data[i] ^= 1 << rng.randrange(8)
    elif kind == 'overwrite':
        start = int((len(data) - 8) * how[0]) + 8
        data[start:start + how[1]] = bytes(rng.randrange(256) for _ in range(how[1]))
    elif kind == 'append':
        data += how[0]
    else:
        _mislabelled(source, path)
        return path
    path.write_bytes(bytes(data))
    return path


def _alarm(_signum, _frame):
    raise TimeoutError('hang')


def _run(argv):
    """(exit code, stderr lines) of the command line, in-process, a hang failing it."""
    err, out = io.StringIO(), io.StringIO()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HANG_S)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    lines = err.getvalue().splitlines()
    assert 'hang' not in err.getvalue(), (argv, lines)
    return code, lines


def _argv(command, bag, tmp_path):
    out = str(tmp_path / 'out')
    return {'report': ['report', bag, '--out', out, '--no-figures'],
            'report --partial': ['report', bag, '--out', out, '--no-figures', '--partial'],
            'recover': ['recover', bag, str(tmp_path / 'recovered.mcap')],
            'view --still': ['view', bag, '--still', str(tmp_path / 'still.png')],
            'view': ['view', bag, '--port', '0', '--rate', '100'],
            'simulate --delay-from': ['simulate', '--delay-from', bag, '--duration', '0.05',
                                      '--no-figures', '--out', out]}[command]


def _state(path):
    """'whole', 'damaged' (readable in part), 'unreadable', 'mislabelled' or 'not mcap'."""
    try:
        damage = scan(path)
    except ValueError as exc:
        return 'mislabelled' if 'mislabelled' in str(exc) else 'not mcap'
    return 'whole' if damage.whole else 'damaged' if damage.messages else 'unreadable'


@SETTINGS
@given(damage=DAMAGE, command=st.sampled_from(COMMANDS_OF))
def test_a_damaged_bag_is_said_to_be_so_and_never_ends_in_a_traceback(bags, tmp_path, damage,
                                                                      command):
    source = bags['realtime' if command == 'simulate --delay-from' else 'offline']
    bag = _damaged(source, damage, tmp_path / 'damaged.mcap')
    state = _state(bag)
    code, lines = _run(_argv(command, str(bag), tmp_path))
    said = [line for line in lines if line.startswith(('error:', 'warning:'))]
    assert code in (0, 1, 2), (command, damage, code, lines)
    if state == 'whole':
        return                                   # e.g. garbage appended behind the end
    assert said, (command, damage, state, code, lines)
    if state == 'mislabelled':     # made so, or a flipped bit in a schema's name
        assert code == 2 and 'the bag is mislabelled' in said[0], lines
    elif state in ('unreadable', 'not mcap'):
        assert code in (1, 2) and len(said) == 1, (command, damage, code, lines)
    elif command in ('report --partial', 'recover'):
        assert said[0].startswith('warning:') and code == 0, (command, damage, lines)
    else:
        # the damage first, then the work on what it holds: exit 1, or 2 where what is
        # left lacks what the command needs (the states, a real-time bag's clock), said
        assert code in (1, 2) and ('torn' in said[0] or 'corrupted' in said[0]), (command,
                                                                                   lines)


def test_the_fifteen_damaged_files_each_get_one_clear_answer(bags, tmp_path):
    # truncated at 10, 50 and 99 %, 100 bit flips with four seeds, an empty file, random
    # bytes, random bytes behind the magic, a mislabelled schema: through report, what each
    # is said to be
    source = bags['offline']
    data = source.read_bytes()
    rng = random.Random(0)
    made = {f'truncated {p} %': data[:len(data) * p // 100] for p in (10, 50, 99)}
    for seed in range(4):
        flipped = bytearray(data)
        r = random.Random(seed)
        for _ in range(100):
            i = r.randrange(8, len(flipped))
            flipped[i] ^= 1 << r.randrange(8)
        made[f'100 bit flips, seed {seed}'] = bytes(flipped)
    made['empty'] = b''
    made['random bytes'] = bytes(rng.randrange(256) for _ in range(4096))
    made['random bytes behind the magic'] = data[:8] + bytes(rng.randrange(256)
                                                             for _ in range(4096))
    answers = {}
    for name, content in made.items():
        path = tmp_path / 'bag.mcap'
        path.write_bytes(content)
        answers[name] = _run(_argv('report', str(path), tmp_path))
    path = _mislabelled(source, tmp_path / 'mislabelled.mcap')
    answers['mislabelled'] = _run(_argv('report', str(path), tmp_path))
    for name, (code, lines) in answers.items():
        first = lines[0] if lines else ''
        if name.startswith('truncated'):
            assert code == 1 and 'torn (its writer never finished it)' in first, (name, lines)
        elif name in ('empty', 'random bytes'):
            assert code == 2 and 'must be an MCAP bag' in first, (name, lines)
        elif name == 'mislabelled':
            assert code == 2 and 'mislabelled' in first, (name, lines)
        else:
            assert code == 1 and 'corrupted' in first, (name, lines)


def test_a_finished_bag_reads_in_log_time_order_and_whole(tmp_path):
    # chunks whose messages interleave in time come out merged, as the mcap library's
    # log-time order gives them
    path = tmp_path / 'interleaved.mcap'
    with BagWriter(path, chunk_size=256) as bag:
        bag.add_topic(COMMANDS, 'std_msgs/msg/Float64MultiArray')
        for t in list(range(0, 100, 2)) + list(range(1, 100, 2)):
            bag.write(COMMANDS, cdr.encode_float64_multi_array([float(t)] * 7), t * 1000)
    reader = BagReader(path)
    times = [message.log_time for _schema, _channel, message in reader]
    assert times == sorted(times) and len(times) == 100
    assert reader.damage.whole and reader.damage.chunks > 2


def test_a_torn_bag_reads_every_complete_chunk_in_file_order(bags, tmp_path):
    data = bags['realtime'].read_bytes()
    (tmp_path / 'torn.mcap').write_bytes(data[:len(data) // 2])
    whole = [m[2] for m in read_messages(bags['realtime'])]
    damage = []
    torn = [m[2] for m in read_messages(tmp_path / 'torn.mcap', damage=damage)]
    assert 0 < len(torn) < len(whole) and torn == whole[:len(torn)]
    assert not damage[0].finished and not damage[0].corrupted
    assert np.isclose(damage[0].span_s, (torn[-1] - torn[0]) * 1e-9)

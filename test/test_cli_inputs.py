"""Bad input at the command line: generated arguments and files for each subcommand, run
in-process. Whatever comes in, no traceback escapes, the exit code is 0, 1 or 2, and a
non-zero exit prints one `error:` line naming the input it refuses. Work that valid input
would start is kept tiny (short durations, no figures, one sample), or, for the commands
whose smallest work takes seconds (gains, compare), only input their checks refuse is made."""
import argparse
import contextlib
import io
import math

from hypothesis import assume
from hypothesis import given
from hypothesis import HealthCheck
from hypothesis import settings
from hypothesis import strategies as st
import pytest

from exo_rmrctc.cli import build_parser
from exo_rmrctc.cli import main
from exo_rmrctc.cli.args import param_spec
from exo_rmrctc.cli.condition_flags import CONDITION_FLAGS

SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

NUMBERS = st.one_of(
    st.integers(min_value=-10 ** 12, max_value=10 ** 12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(['0', '-0', '1e308', '-1e-300', 'nan', 'inf', '-inf', '', 'abc', '1,5',
                     '0x10', ' 3']))


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """{kind: path} of every kind of file the commands may be handed."""
    from exo_rmrctc.core.params import load_config
    from exo_rmrctc.core.run_setup import build_setup
    from exo_rmrctc.core.simulator import simulate
    from exo_rmrctc.io.mcap_ros2 import BagWriter
    from exo_rmrctc.io.run_bag import write_run
    root = tmp_path_factory.mktemp('inputs')
    out = {'missing': root / 'missing.mcap', 'folder': root}
    (root / 'empty').write_bytes(b'')
    out['empty'] = root / 'empty'
    (root / 'junk').write_bytes(bytes(range(256)) * 8)
    out['junk'] = root / 'junk'
    bag = root / 'run.mcap'
    write_run(simulate(build_setup(load_config()), 'rmrctc', duration=0.05), bag)
    out['bag'] = bag
    data = bag.read_bytes()
    (root / 'torn.mcap').write_bytes(data[:len(data) // 2])
    out['torn'] = root / 'torn.mcap'
    with BagWriter(root / 'foreign.mcap') as other:      # an MCAP of none of our topics
        other.add_topic('/chatter', 'std_msgs/msg/String')
    out['foreign'] = root / 'foreign.mcap'
    (root / 'broken.yaml').write_text('joint_controller:\n  ros__parameters: {kp: [1, 2\n')
    out['broken_yaml'] = root / 'broken.yaml'
    (root / 'unknown.yaml').write_text('nobody:\n  ros__parameters: {x: 1}\n')
    out['unknown_yaml'] = root / 'unknown.yaml'
    (root / 'bad.csv').write_text('t,a\n0,1\n1,x\n')
    out['bad_csv'] = root / 'bad.csv'
    return out


def _run(argv):
    """(exit code, stderr lines) of the command line, in-process."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as exc:          # argparse: 2 for a bad argument, 0 for --help
            code = exc.code
    return code, err.getvalue().splitlines()


def _check(argv, offending):
    code, lines = _run(argv)
    assert code in (0, 1, 2), (argv, code, lines)
    if code:
        errors = [line for line in lines if line.startswith('error:')]
        assert len(errors) == 1, (argv, lines)
        assert any(o in errors[0] for o in offending), (argv, errors[0], offending)
        assert not any('Traceback' in line for line in lines), (argv, lines)
    return code


def _small(value, most):
    """Whether `value` is not a number above `most`: a valid count or duration beyond it
    would start real work (123710 Monte Carlo samples were drawn once, an hour and a half
    of running), which is not this test's subject; every bad value still is."""
    try:
        number = float(value)
    except ValueError:
        return True
    return not (math.isfinite(number) and number > most)


def _refused(argv):
    """Whether argparse refuses argv (its checks run before any work)."""
    parser = build_parser()
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            parser.parse_args(argv)
    except SystemExit:
        return True
    return False


BY_FLAG = {row.flag: row for row in CONDITION_FLAGS}
# the condition flags that take a number, a file, or one of a list (from the table, so that a
# new flag is tested here as it is added)
CONDITION_NUMBERS = tuple(row.flag for row in CONDITION_FLAGS if row.takes in ('number', 'joints'))
CONDITION_FILES = tuple(row.flag for row in CONDITION_FLAGS if row.takes in ('files', 'bag'))
CONDITION_CHOICES = tuple(row.flag for row in CONDITION_FLAGS if row.takes == 'choice')


def _graph(flags):
    """The flags of `flags` that run and params take too."""
    return tuple(f for f in flags if not BY_FLAG[f].offline)


def _paired():
    """One option of a pair -> the other with a valid value, so that the pair's own check
    does not speak first: the subject options, and the condition flags given together (with
    their parameter's default)."""
    pairs = {'--weight-lb': ['--height-in', '70'], '--height-in': ['--weight-lb', '170']}
    for row in CONDITION_FLAGS:
        if row.together:
            other = BY_FLAG[row.together]
            pairs[row.flag] = [other.flag, str(param_spec(other.section, other.param).default)]
            pairs[other.flag] = [row.flag, str(param_spec(row.section, row.param).default)]
    return pairs


PAIRED = _paired()


@SETTINGS
@given(option=st.sampled_from(('--duration',) + CONDITION_NUMBERS), value=NUMBERS)
def test_simulate_numbers(tmp_path, option, value):
    assume(option != '--duration' or _small(value, 0.05))
    argv = ['simulate', '--no-figures', '--out', str(tmp_path / 'o'), '--scenario',
            'simultaneous', option, value]
    if option != '--duration':
        argv += ['--duration', '0.01']
    _check(argv + PAIRED.get(option, []), [option, value])


@SETTINGS
@given(kind=st.sampled_from(['missing', 'folder', 'empty', 'junk', 'torn', 'foreign',
                             'broken_yaml', 'unknown_yaml', 'bad_csv', 'bag']),
       option=st.sampled_from(CONDITION_FILES + ('--csv-path',)))
def test_simulate_files(tmp_path, files, kind, option):
    path = str(files[kind])
    argv = ['simulate', '--no-figures', '--out', str(tmp_path / 'o'), '--duration', '0.01',
            option, path]
    if option == '--csv-path':
        argv += ['--scenario', 'csv']
    _check(argv, [option, path])


@pytest.mark.slow
@SETTINGS
@given(option=st.sampled_from(['--samples', '--seed', '--processes', '--duration']),
       value=NUMBERS)
def test_robustness_numbers(tmp_path, option, value):
    assume(_small(value, {'--duration': 0.05, '--samples': 4, '--processes': 4}.get(
        option, math.inf)))
    argv = ['robustness', '--quiet', '--out', str(tmp_path / 'o'), option, value]
    base = {'--samples': '1', '--duration': '0.01', '--processes': '1'}
    for name, default in base.items():
        if name != option:
            argv += [name, default]
    _check(argv, [option, value, 'monte_carlo.jsonl'])


@SETTINGS
@given(option=st.sampled_from(CONDITION_CHOICES),
       value=st.one_of(NUMBERS, st.sampled_from(['Realistic', 'builtin ', 'ode', '-x'])),
       command=st.sampled_from(['simulate', 'params', 'run']))
def test_condition_choices_refuse_what_they_do_not_list(option, value, command):
    assume(value not in BY_FLAG[option].choices)
    assert _check([command, option, value], [option]) == 2


@SETTINGS
@given(kind=st.sampled_from(['missing', 'folder', 'empty', 'junk', 'torn', 'foreign',
                             'broken_yaml', 'bag']),
       command=st.sampled_from(['report', 'recover']))
def test_bag_commands_files(tmp_path, files, kind, command):
    path = str(files[kind])
    argv = ([command, path, '--out', str(tmp_path / 'r'), '--no-figures'] if command == 'report'
            else [command, path, str(tmp_path / 'out.mcap')])
    _check(argv, ['BAG', path])


@SETTINGS
@given(option=st.sampled_from(('--duration', '--domain-id') + _graph(CONDITION_NUMBERS)),
       value=NUMBERS)
def test_params_numbers(tmp_path, option, value):
    argv = ['params', '-o', str(tmp_path / 'p.yaml'), option, value]
    _check(argv + PAIRED.get(option, []), [option, value])


@SETTINGS
@given(option=st.sampled_from(['--weight-lb', '--height-in', '--payload-kg']), value=NUMBERS,
       command=st.sampled_from(['model', 'urdf']))
def test_model_numbers(tmp_path, option, value, command):
    argv = [command, option, value] + PAIRED.get(option, [])
    if command == 'urdf':
        argv += ['-o', str(tmp_path / 'leg.urdf')]
    _check(argv, [option, value])


@SETTINGS
@given(data=st.data())
def test_slow_commands_refuse_what_they_cannot_take(files, data):
    # gains and compare do seconds of work on valid input: only what their checks refuse
    command = data.draw(st.sampled_from(['gains', 'compare', 'run']))
    if command == 'gains':
        choice = data.draw(st.sampled_from(['--delay', 'CONFIG']))
        if choice == '--delay':
            value = data.draw(NUMBERS)
            argv, offending = ['gains', '--delay', value], ['--delay', value]
        else:
            value = str(files[data.draw(st.sampled_from(['missing', 'folder', 'broken_yaml',
                                                          'unknown_yaml', 'junk']))])
            argv, offending = ['gains', value], ['CONFIG', value]
    else:
        option = data.draw(st.sampled_from(_graph(CONDITION_NUMBERS) + ('--duration',)
                                           if command == 'run' else CONDITION_NUMBERS))
        value = data.draw(NUMBERS)
        argv, offending = [command, option, value], [option, value]
        if command == 'run':
            argv += ['--bag', '/nonexistent/run.mcap']
    assume(_refused(argv) or command == 'gains' and argv[1] != '--delay')
    assert _check(argv, offending) == 2


@pytest.mark.parametrize('argv, says', [
    (['simulate', '--duration', '-1'], '--duration must be in (0'),
    (['simulate', '--config', 'missing.yaml'], '--config must be an existing file'),
    (['params', '--config', 'missing.yaml'], '--config must be an existing file'),
    (['simulate', '--config', '{broken_yaml}'], 'not valid YAML (line 3, column 1'),
    (['simulate', '--delay-from', 'missing.mcap'], '--delay-from must be an existing file'),
    (['report', 'nonexistent.mcap', '--out', 'r'], 'BAG must be an existing file'),
    (['report', '{bad_csv}', '--out', 'r'], 'BAG must be an MCAP bag'),
    (['recover', '{bad_csv}', 'out.mcap'], 'BAG must be an MCAP bag'),
    (['robustness', '--samples', '-3'], '--samples must be in [1'),
    (['robustness', '--samples', '0'], '--samples must be in [1'),
    (['run', '--bag', '/nonexistent/dir/b.mcap'], '--bag must be in an existing folder'),
    (['run', '--bag', '{bag}'], '--bag must not be an earlier run; --force'),
    (['gains', '--delay', '99'], '--delay must be in [0, 16]'),
    (['run', '--duration', '0', '--bag', 'b.mcap'], '--duration must be in (0'),
    (['run', '--duration', '-5', '--bag', 'b.mcap'], '--duration must be in (0'),
    (['run', '--respawn', 'joint_controller', '--bag', 'b.mcap'],
     '--respawn must name nodes that run in a process of their own'),
    (['run', '--separate', '--respawn', 'recorder', '--bag', 'b.mcap'],
     '--respawn must name nodes that run in a process of their own'),
    (['run', '--separate', '--sim-time', '--respawn', 'model_node', '--bag', 'b.mcap'],
     '--respawn needs a real-time run'),
    (['mode', 'sprint'], "argument mode: invalid choice: 'sprint'"),
    (['view', 'missing.mcap'], 'BAG must be an existing file'),
    (['view', '.'], 'RUN_DIR must hold the run.mcap'),
    (['view', '{bad_csv}'], 'BAG must be an MCAP bag'),
    (['view', 'missing.mcap', '--rate', '0'], '--rate must be in (0'),
    (['estop', 'heartbeat', '--rate', '0'], '--rate must be in (0'),
    (['simulate', '--plant-weight-lb', '-5'], '--plant-weight-lb must be in [40, 500] lb'),
])
def test_each_reported_bad_input_is_one_line_and_exit_2(files, tmp_path, monkeypatch, argv,
                                                        says):
    monkeypatch.chdir(tmp_path)
    argv = [a.format(**{k: str(v) for k, v in files.items()}) for a in argv]
    code, lines = _run(argv)
    assert code == 2 and len(lines) == 1 and lines[0].startswith('error: '), lines
    assert says in lines[0], lines


def test_a_bag_without_the_topics_of_a_run_names_them(files, tmp_path):
    code, lines = _run(['report', str(files['foreign']), '--out', str(tmp_path / 'r'),
                        '--no-figures'])
    assert code == 2 and lines == [f'error: {files["foreign"]}: no valid /joint_states '
                                   'messages'], lines


def test_the_number_type_names_the_argument_and_its_bounds():
    from exo_rmrctc.cli.args import number
    parse = number('--x', float, 0.0, 1.0, lo_open=True, unit='s')
    assert parse('0.5') == 0.5
    for bad, says in (('0', 'in (0, 1] s'), ('nan', 'finite'), ('x', 'a number')):
        with pytest.raises(argparse.ArgumentTypeError, match=r'--x must be .*\(--x: '):
            parse(bad)
        with pytest.raises(argparse.ArgumentTypeError, match=says.replace('(', r'\(')
                           .replace(']', r'\]')):
            parse(bad)
    with pytest.raises(argparse.ArgumentTypeError, match='finite'):
        number('--y')('1e400')                 # beyond a float: inf


def test_a_report_goes_beside_its_bag_unless_told(files, tmp_path):
    import shutil
    bag = tmp_path / 'r1.mcap'
    shutil.copy(files['bag'], bag)
    code, lines = _run(['report', str(bag), '--no-figures'])
    assert code == 0 and lines == [], lines
    assert (tmp_path / 'r1' / 'summary.json').is_file()

import argparse
import math
import pathlib
import shlex
import xml.etree.ElementTree as ET

import pytest

from exo_rmrctc.cli import build_parser
from exo_rmrctc.cli import main
from exo_rmrctc.cli.args import param_spec
from exo_rmrctc.cli.condition_flags import CONDITION_FLAGS
from exo_rmrctc.cli.condition_flags import condition_overrides

CONFIG = pathlib.Path(__file__).resolve().parents[1] / 'config'


def test_model_prints_segment_table(capsys):
    assert main(['model', '--weight-lb', '180', '--height-in', '70']) == 0
    out = capsys.readouterr().out
    for word in ('thigh', 'shank', 'foot', 'hip_flexion', 'M(0) eigenvalues'):
        assert word in out


def test_model_rejects_absurd_input(capsys):
    assert main(['model', '--weight-lb', '-3', '--height-in', '70']) == 2
    assert capsys.readouterr().err == ('error: --weight-lb must be in [40, 500] lb '
                                       '(--weight-lb: -3)\n')


def test_urdf_written_to_file(tmp_path):
    path = tmp_path / 'leg.urdf'
    assert main(['urdf', '--paper', '-o', str(path)]) == 0
    assert ET.parse(path).getroot().get('name') == 'exo_rmrctc_leg'


@pytest.mark.slow
def test_gains_flags_the_paper_gains(capsys):
    assert main(['gains', '--conditions', 'ideal', str(CONFIG / 'paper_table5.yaml'),
                 '--check']) == 1
    out = capsys.readouterr().out
    assert out.count('UNSTABLE') >= 14
    assert main(['gains', '--check', '--poles']) == 0
    out = capsys.readouterr().out
    assert 'UNSTABLE' not in out and 'loop 2 J_min:' in out


def test_simulate_a_csv_trajectory(tmp_path):
    import json

    import numpy as np
    t = np.linspace(0, 1, 11)
    q = np.zeros((11, 7))
    q[:, 1] = 0.2 * t
    path = tmp_path / 'move.csv'
    np.savetxt(path, np.column_stack([t, q]), delimiter=',', header='t,q1,q2,q3,q4,q5,q6,q7',
               comments='')
    out = tmp_path / 'sim'
    assert main(['simulate', '--scenario', 'csv', '--csv-path', str(path), '--out', str(out),
                 '--no-figures']) == 0
    data = json.loads((out / 'summary.json').read_text())
    assert data['scenario'] == 'csv' and data['duration_s'] == 1.0


def test_simulate_takes_every_condition_flag(tmp_path):
    # the condition flags are the stable interface scripts use; each lands in the run's meta
    import json
    out = tmp_path / 'sim'
    assert main(['simulate', '--scenario', 'simultaneous', '--duration', '0.2', '--out',
                 str(out), '--no-figures', '--conditions', 'ideal', '--plant-weight-lb', '190',
                 '--plant-height-in', '72', '--payload-kg', '2', '--friction-scale', '1.5',
                 '--omega-brk', '0.05', '--omega-brk-scale', '0.5', '--delay-periods', '2',
                 '--encoder-bits', '16', '--velocity-filter-hz', '150']) == 0
    meta = json.loads((out / 'summary.json').read_text())['meta']
    assert meta['plant_subject'].startswith('190 lb, 72 in') and '2 kg' in meta['plant_subject']
    assert meta['plant_friction_scale'] == 1.5 and meta['friction_omega_brk'] == 0.05
    assert meta['plant_friction_omega_brk'] == 0.025
    assert meta['delay_periods'] == 2 and meta['encoder_bits'] == 16
    assert meta['velocity_filter_hz'] == [150.0] * 7
    # the default is the realistic set
    assert main(['simulate', '--scenario', 'simultaneous', '--duration', '0.2', '--out',
                 str(out), '--no-figures']) == 0
    meta = json.loads((out / 'summary.json').read_text())['meta']
    assert meta['config_source'].endswith('realistic.yaml') and meta['delay_periods'] == 1
    assert meta['controller'] == 'rmrctc-observer'
    # files layer on top of the condition set, a later one winning; a controller by name
    assert main(['simulate', '--scenario', 'simultaneous', '--duration', '0.2', '--out',
                 str(out), '--no-figures', '--conditions', 'realistic', '--config',
                 str(CONFIG / 'realtime.yaml'), '--controller', 'rmrctc']) == 0
    meta = json.loads((out / 'summary.json').read_text())['meta']
    assert meta['config_source'].endswith(f'realistic.yaml + {CONFIG / "realtime.yaml"}')
    assert meta['controller'] == 'rmrctc'


@pytest.mark.slow
def test_gains_check_lists_unstable_poses_of_the_range_of_motion(capsys):
    # the shipped ideal gains (designed for the protocol's poses, no delay) are unstable
    # somewhere in the range of motion once a command is one period late
    assert main(['gains', '--conditions', 'ideal', '--delay', '1', '--check']) == 1
    captured = capsys.readouterr()
    assert 'unstable cases' in captured.out and 'UNSTABLE' in captured.out
    # its progress on stderr, the figures alone on stdout
    assert 'gains: the coupled loop 0/' in captured.err and 'gains:' not in captured.out
    for controller in ('rmrctc', 'rmrctc-weighted'):  # the realistic set's gains hold
        assert main(['gains', '--controller', controller, '--check']) == 0


OFFLINE = ('simulate', 'compare', 'robustness')
GRAPH = ('run', 'params')
# what a command needs besides its condition flags to parse
REQUIRED = {'run': ['--bag', 'b.mcap']}


def _commands():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


@pytest.mark.parametrize('command', OFFLINE + GRAPH)
def test_every_condition_flag_is_on_each_command_that_takes_them(command):
    options = {s: a for a in _commands()[command]._actions for s in a.option_strings}
    for row in CONDITION_FLAGS:
        if row.offline and command in GRAPH:
            assert row.flag not in options, (command, row.flag)
            continue
        action = options[row.flag]
        assert action.dest == row.dest and action.help, (command, row.flag)
        assert action.help == (row.graph_help or row.help if command in GRAPH else row.help)


def _other_than_default(spec):
    """A value of the parameter within its bounds that is not its default."""
    if spec.kind == 'str':
        return next(c for c in spec.choices if c != spec.default)
    kind = int if spec.kind == 'int' else float
    return next(kind(v) for v in (spec.lo, spec.hi, spec.lo + 1, spec.default + 1)
                if math.isfinite(v) and spec.lo <= v <= spec.hi and v != spec.default)


def _argv(row, tmp_path):
    """(argv giving the row's flag a valid value, {(section, name): the value it sets})."""
    if row.takes == 'switch':
        return [row.flag], {(row.section, row.param): row.subject}
    if row.takes == 'files':
        return [row.flag, str(CONFIG / 'realtime.yaml')], {}
    if row.takes == 'bag':
        from exo_rmrctc.io.mcap_ros2 import MAGIC
        bag = tmp_path / 'delays.mcap'
        bag.write_bytes(MAGIC)                  # the parser checks the start of the file only
        return [row.flag, str(bag)], {(row.section, row.param): str(bag)}
    if not row.section:
        return [row.flag, row.choices[-1]], {}
    spec = param_spec(row.section, row.param)
    if row.takes == 'joints':
        value = 1.0 + max(spec.default)             # one number, set on every joint
        sets = {(row.section, row.param): [value] * spec.length}
    else:
        value = _other_than_default(spec)
        sets = {(row.section, row.param): value}
    if row.subject:
        sets[(row.section, row.subject_param)] = row.subject
    return [row.flag, str(value)], sets


@pytest.mark.parametrize('command', OFFLINE + GRAPH)
def test_each_condition_flag_sets_the_parameter_its_row_names(command, tmp_path):
    from exo_rmrctc.core.params import load_config
    by_flag = {row.flag: row for row in CONDITION_FLAGS}
    partners = {row.together: by_flag[row.flag] for row in CONDITION_FLAGS if row.together}
    partners.update({row.flag: by_flag[row.together] for row in CONDITION_FLAGS if row.together})
    parser = build_parser()
    base = [command] + REQUIRED.get(command, [])
    nothing = condition_overrides(parser.parse_args(base))
    assert nothing == {section: {} for section in nothing} and '/**' in nothing
    for row in CONDITION_FLAGS:
        if row.offline and command in GRAPH:
            continue
        argv, sets = _argv(row, tmp_path)
        if row.flag in partners:
            more, also = _argv(partners[row.flag], tmp_path)
            argv, sets = argv + more, {**sets, **also}
            with pytest.raises(ValueError, match='must be given together'):
                condition_overrides(parser.parse_args(base + argv[:2]))
        overrides = condition_overrides(parser.parse_args(base + argv))
        given = {(section, name): value for section, values in overrides.items()
                 for name, value in values.items()}
        assert given == sets, (command, row.flag)
        config = load_config(None, overrides)       # the names are parameters of the tables
        assert {key: config[key[0]][key[1]] for key in sets} == sets, (command, row.flag)


def _file(tmp_path, name, joint_controller):
    path = tmp_path / name
    body = ''.join(f'    {key}: {value}\n' for key, value in joint_controller.items())
    path.write_text(f'joint_controller:\n  ros__parameters:\n{body}')
    return str(path)


@pytest.mark.parametrize('command', ['simulate', 'run'])
def test_a_gain_file_changes_that_gain_of_the_realistic_set_and_nothing_else(command,
                                                                          tmp_path):
    # --config layers on the chosen set (realistic unless --conditions ideal): a file with
    # one gain changes that gain of the controller that runs, and every other parameter is
    # the realistic set's
    from exo_rmrctc.cli.common import conditions_config
    from exo_rmrctc.cli.run import _graph_config
    from exo_rmrctc.config import graph_files
    from exo_rmrctc.config import offline_files
    from exo_rmrctc.core.params import load_config
    gain = [60.0] * 7
    path = _file(tmp_path, 'mine.yaml', {'observer_kv': gain})
    base = [command] + REQUIRED.get(command, [])
    parser = build_parser()
    load = conditions_config if command == 'simulate' else _graph_config
    mine = load(parser.parse_args(base + ['--config', path]))
    realistic = load(parser.parse_args(base))
    assert mine['joint_controller']['observer_kv'] == gain
    assert mine['/**']['controller'] == realistic['/**']['controller'] == 'rmrctc-observer'
    for section in mine.sections:
        for name, value in mine[section].items():
            if (section, name) not in (('joint_controller', 'observer_kv'), ):
                assert value == realistic[section][name], (section, name)
    ideal = load(parser.parse_args(base + ['--conditions', 'ideal', '--config', path]))
    assert ideal['/**']['controller'] == 'rmrctc'
    assert offline_files(None, [path])[0] == offline_files('realistic')[0]
    assert graph_files(None, [path]) == offline_files('realistic', [path])
    assert load_config(offline_files('ideal', [path]))['plant_simulator']['encoder_bits'] == 0


def test_a_file_with_another_laws_gains_is_named_in_a_warning(tmp_path, capsys):
    # gains the running law does not read are named with the laws that do; the hold mode's
    # kp and kv are read by every law, and the packaged files, which carry every law's gains,
    # are not warned of
    path = _file(tmp_path, 'ctc.yaml', {'ctc_kp': [9000.0] * 7, 'kp': [100.0] * 7})
    out = tmp_path / 'out'
    assert main(['simulate', '--config', path, '--duration', '0.05', '--out', str(out)]) == 0
    err = capsys.readouterr().err
    assert err == (f'warning: {path} sets ctc_kp, the gains of ctc, but the controller that '
                   'runs is rmrctc-observer: they do not act (--controller chooses the law)\n')
    assert main(['simulate', '--config', path, '--controller', 'ctc', '--duration', '0.05',
                 '--out', str(out)]) == 0
    assert capsys.readouterr().err == ''
    # a file that tunes the running law too (as a parameter dump does every law) is quiet
    both = _file(tmp_path, 'both.yaml', {'ctc_kp': [9000.0] * 7, 'observer_kv': [60.0] * 7})
    assert main(['simulate', '--config', both, '--duration', '0.05', '--out', str(out)]) == 0
    assert capsys.readouterr().err == ''


def test_simulate_says_first_what_it_runs(tmp_path, capsys):
    path = _file(tmp_path, 'mine.yaml', {'kp': [100.0] * 7})
    assert main(['simulate', '--conditions', 'ideal', '--config', path, '--plant-weight-lb',
                 '180', '--plant-height-in', '70', '--delay-periods', '2', '--duration',
                 '0.05', '--out', str(tmp_path / 'out')]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == (f'conditions: {path}; controller rmrctc; model paper Table 5 (163 lb, '
                     '67 in); plant 180 lb, 70 in (builtin); delay 2 period(s); exact '
                     'positions, exact velocities')


def test_compare_and_robustness_say_first_what_they_run(tmp_path, capsys, monkeypatch):
    from exo_rmrctc.analysis import paper_comparison
    monkeypatch.setattr(paper_comparison, 'comparison', lambda *a, **k: None)
    monkeypatch.setattr(paper_comparison, 'markdown', lambda *a, **k: 'the tables')
    assert main(['compare', '--conditions', 'ideal', '--delay-periods', '2']) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == ('conditions: the built-in defaults; controllers '
                     f'{", ".join(paper_comparison.COMPARED)}; model paper Table 5 (163 lb, '
                     '67 in); plant paper Table 5 (163 lb, 67 in) (builtin); delay 2 '
                     'period(s); exact positions, exact velocities')
    assert main(['robustness', '--quiet', '--samples', '1', '--duration', '0.01',
                 '--processes', '1', '--controller', 'ctc', '--out', str(tmp_path / 'mc')]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith('conditions: ') and '; controller ctc; ' in first, first


def _example_options(example):
    """The options an example command line gives (its words that start with --)."""
    return [word.split('=')[0] for word in shlex.split(example) if word.startswith('--')]


@pytest.mark.parametrize('command', sorted(_commands()))
def test_every_command_has_a_description_examples_and_help_on_each_option(command):
    parser = _commands()[command]
    assert parser.description and len(parser.description) > 40, command
    head, _, examples = parser.epilog.partition('examples:\n')
    assert not head and examples, command
    for line in examples.splitlines():
        example = line.strip().split(' && ')[0].split(' > ')[0]
        assert example.startswith(f'exo-rmrctc {command}'), (command, line)
        for option in _example_options(example):
            assert option in parser._option_string_actions, (command, option)
    for action in parser._actions:
        assert action.help, (command, action.dest)


def test_the_help_shows_defaults_its_text_does_not_state(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(['robustness', '--help'])
    out = capsys.readouterr().out
    assert 'local worker processes (default: 2)' in out
    assert 'examples:\n  exo-rmrctc robustness --out out/table7' in out


class _Stream:
    def __init__(self, tty):
        self.text, self.tty = '', tty

    def write(self, text):
        self.text += text

    def flush(self):
        pass

    def isatty(self):
        return self.tty


def test_progress_goes_to_a_log_as_lines_at_most_every_interval_and_is_redrawn_on_a_terminal():
    from exo_rmrctc.cli.progress import LOG_INTERVAL_S
    from exo_rmrctc.cli.progress import ProgressLine
    now = [0.0]
    log = ProgressLine('gains', _Stream(tty=False), clock=lambda: now[0])
    for done in range(4):
        log('the sweep', done, 3)
        now[0] += LOG_INTERVAL_S / 2
    log.close()
    assert log.stream.text == ('gains: the sweep 0/3 cases (0 s)\n'
                               f'gains: the sweep 2/3 cases ({LOG_INTERVAL_S:.0f} s)\n')
    terminal = ProgressLine('gains', _Stream(tty=True), clock=lambda: now[0])
    terminal('the sweep', 1, 3)
    terminal.close()
    assert terminal.stream.text.startswith('\r\033[Kgains: the sweep 1/3')
    assert terminal.stream.text.endswith('\r\033[K') and '\n' not in terminal.stream.text


def test_the_recorded_topics_are_one_a_line_without_those_nothing_published(capsys):
    from exo_rmrctc.cli.common import print_coverage
    print_coverage({'recording': {
        '/joint_states': {'received': 6370, 'lost': 0, 'coverage': '100.00 %'},
        '/exo/heartbeat': {'received': 0, 'lost': 0, 'coverage': 'lost: 0'},
        '/diagnostics': {'received': 28, 'lost': 'n/a', 'coverage': 'lost: n/a'}}})
    assert capsys.readouterr().out.splitlines() == [
        'recorded (messages, share of those published):',
        '  /joint_states     6370 (100.00 %)',
        '  /diagnostics        28 (lost: n/a)']

"""What several commands share: the subject options, the parameters of the condition flags
(condition_flags.py) and the tables a run prints."""
import sys

from exo_rmrctc.cli.args import param_number
from exo_rmrctc.cli.condition_flags import condition_overrides
from exo_rmrctc.config import idle_gain_warnings
from exo_rmrctc.config import offline_files
from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.params import load_config

__all__ = ['add_partial_arg', 'opened_bag', 'add_subject_args', 'subject_from',
           'add_controller_arg', 'conditions_path', 'conditions_config', 'warn_idle_gains',
           'print_joint_table', 'print_loops', 'print_coverage']


def add_partial_arg(p):
    p.add_argument('--partial', action='store_true',
                   help='a torn or corrupted bag: use what it holds and exit 0 (without: the '
                        'same work, then exit 1)')


def opened_bag(path, partial, why=''):
    """(exit code, line) of a bag for the command that reads it: (0, '') for a whole one; for
    a torn or corrupted one its line (io.bag_reader.Damage.line), on stderr first as the
    command's error, and 1; with partial, as a warning, and 0; partial None: a command
    without --partial (a run whose bag is torn has failed), why: what made it so.
    io.bag_reader.DamagedBag where nothing in it is readable."""
    from exo_rmrctc.io.bag_reader import DamagedBag
    from exo_rmrctc.io.bag_reader import scan
    damage = scan(path)
    if damage.whole:
        return 0, ''
    line = damage.line() + (f' ({why})' if why else '')
    if not damage.messages:
        raise DamagedBag(line)
    if partial:
        print(f'warning: {line} (--partial: what it holds is used)', file=sys.stderr,
              flush=True)
        return 0, line
    then = '' if partial is None else ' (what it holds is used, then exit 1; --partial: exit 0)'
    print(f'error: {line}{then}', file=sys.stderr, flush=True)
    return 1, line


def add_subject_args(parser):
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--paper', action='store_true',
                       help="Table 5's subject (default when no weight/height is given)")
    group.add_argument('--weight-lb', type=param_number('--weight-lb', '/**', 'model_weight_lb'),
                       help='body weight, lb (Eqs 1-21)')
    parser.add_argument('--height-in', type=param_number('--height-in', '/**', 'model_height_in'),
                        help='body height, in (with --weight-lb)')
    parser.add_argument('--payload-kg', type=param_number('--payload-kg', '/**',
                                                           'model_payload_kg'), default=0.0,
                        help='point mass at the foot CoM, kg')


def subject_from(args, payload=True):
    """The Subject of the subject options, with its payload (payload False: without)."""
    if args.weight_lb is not None or args.height_in is not None:
        if args.weight_lb is None or args.height_in is None:
            raise ValueError(f'--weight-lb and --height-in must be given together '
                             f'(--weight-lb: {args.weight_lb}, --height-in: {args.height_in})')
        subject = Subject.from_weight_height(weight_lb=args.weight_lb, height_in=args.height_in)
    else:
        subject = Subject.paper()
    return subject.with_payload(args.payload_kg) if payload else subject


def conditions_path(args):
    """The parameter files an offline command layers (exo_rmrctc.config.offline_files)."""
    return offline_files(args.conditions, args.config)


def conditions_config(args, shared=None):
    overrides = condition_overrides(args)
    overrides['/**'].update(shared or {})
    return warn_idle_gains(load_config(conditions_path(args), overrides))


def warn_idle_gains(config):
    """config, after a warning on stderr for each file whose gains the running controller
    does not read (exo_rmrctc.config.idle_gain_warnings)."""
    for line in idle_gain_warnings(config):
        print(line, file=sys.stderr)
    return config


def add_controller_arg(p):
    """--controller: a control law of core.control.laws by name."""
    from exo_rmrctc.core.control.laws import LAWS
    p.add_argument('--controller', choices=list(LAWS),
                   help="the control law (default: the configuration's controller parameter: "
                        "rmrctc-observer in the realistic set, rmrctc, the paper's Eq 54, in "
                        'the ideal one); `exo-rmrctc controllers` lists them')


def _cell(value, width, digits):
    return f'{"-" if value is None else f"{value:.{digits}f}":>{width}s}'


def print_joint_table(data):
    """Per joint: the errors, the peaks, and the torque command's steps and RMS above about
    20 Hz after the start transient (analysis.metrics.torque_quality), with a line that says
    over what."""
    print(f'{"joint":19s} {"max|e| deg":>10s} {"rms deg":>9s} {"peak tau":>9s} '
          f'{"peak fric":>9s} {"max step":>9s} {"p99 step":>9s} {"hf rms":>8s}')
    for name, row in data['joints'].items():
        print(f'{name:19s} {_cell(row["max_abs_error_deg"], 10, 4)} '
              f'{_cell(row["rms_error_deg"], 9, 4)} {_cell(row["peak_torque_nm"], 9, 2)} '
              f'{_cell(row["peak_friction_nm"], 9, 3)} '
              f'{_cell(row["max_torque_step_nm"], 9, 3)} '
              f'{_cell(row["p99_torque_step_nm"], 9, 3)} '
              f'{_cell(row["torque_hf_rms_nm"], 8, 3)}')
    quality = data['torque_quality']
    period = quality['period_s']
    per = f'{period * 1e3:g} ms period' if period else 'period'
    print(f'torque command, N m, after the first {quality["after_s"]:g} s (the start '
          f'transient): its largest and 99th percentile step per {per}, and its RMS above '
          f'about 20 Hz')
    print(f'(the deviation from its centred {quality["moving_mean_s"] * 1e3:g} ms moving '
          f'mean); - where the run is shorter')
    if data.get('plant_state'):
        print(f'errors: the model\'s position less the plant\'s, {data["plant_state"]}')


def print_loops(diag):
    keys = ('mode', 'rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms',
            'on_time_fraction', 'overruns', 'skipped', 'state_to_command_p50_ms',
            'state_rate_hz', 'state_period_p99_ms', 'rejected_messages', 'safe_mode_entries',
            'command_timeouts', 'following_error_faults')
    for name in sorted(diag):
        values = diag[name]
        if name == 'recorder':
            continue                     # its counts are the coverage below
        print(f'{name}: ' + ', '.join(f'{k} {values[k]}' for k in keys if k in values))


def print_coverage(data):
    """What the recorder took of each topic that carried messages, one topic a line (the
    topics of the contract that no node of this run publishes, such as the operator's, left
    out), and the state rows the errors leave out."""
    coverage = {topic: c for topic, c in data.get('recording', {}).items() if c['received']}
    if coverage:
        width = max(len(topic) for topic in coverage)
        print('recorded (messages, share of those published):')
        for topic, c in coverage.items():
            print(f'  {topic:{width}s} {c["received"]:>8d} ({c["coverage"]})')
    rows = data.get('rows_without_fresh_reference')
    if rows:
        print(f'{rows} state rows had no fresh reference or model sample (a gap in the '
              'recording): left out of the errors')

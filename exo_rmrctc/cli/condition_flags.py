"""The condition flags of simulate, compare, robustness, run and params, as one table.

Each row is one flag: the parameter it sets, how its text converts, its help. The table builds
every command's flags (add_condition_args) and the parameter overrides of the flags given
(condition_overrides), and the bad-input tests read it, so that a new flag is one row.
"""
from dataclasses import dataclass

from exo_rmrctc.cli.args import input_file
from exo_rmrctc.cli.args import mcap_file
from exo_rmrctc.cli.args import param_number
from exo_rmrctc.config import CONDITIONS
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.plants.engines import ENGINE_NAMES

__all__ = ['Condition', 'CONDITION_FLAGS', 'SECTIONS', 'add_condition_args',
           'condition_overrides']


@dataclass(frozen=True)
class Condition:
    """One condition flag.

    section, param: the parameter it sets ('' for the flags that choose parameter files).
    takes: what the flag takes, a key of _ARGUMENTS: 'number' (checked against the
        parameter's bounds in the tables), 'joints' (a number, for every joint of a
        per-joint parameter), 'choice' (one of choices), 'switch' (no text: it
        sets param to its subject), 'files' (parameter YAML, repeatable), 'bag' (an MCAP).
    graph_help: its help on run and params, where the graph reads it otherwise.
    offline: only on the offline commands (a graph run has delays of its own to replay).
    subject, subject_param: the subject it selects when given (subject_param: plant_subject,
        the simulated person, or model_subject, the controller's), a later row's winning over
        an earlier.
    together: the flag it must be given with (both or neither).
    """

    flag: str
    section: str
    param: str
    takes: str
    help: str
    graph_help: str = ''
    offline: bool = False
    choices: tuple = ()
    subject: str = ''
    subject_param: str = 'plant_subject'
    together: str = ''

    @property
    def dest(self):
        """The attribute of the parsed arguments that holds it (argparse's own naming)."""
        return self.flag[2:].replace('-', '_')


_IDEAL = ("realistic (default: config/realistic.yaml, docs/results.md) or ideal (the built-in "
          "defaults: the plant is the controller's model, no delay, exact sensors")
_DELAY = 'base periods from a state to its command taking effect'
_PLANT = 'plant_simulator'

# The order is that of the help, and of the plant subject flags' precedence (subject).
CONDITION_FLAGS = (
    Condition('--config', '', '', 'files', 'parameter YAML, layered on top of the --conditions '
              'set (realistic unless --conditions ideal); repeat to layer files, a later one '
              'winning'),
    Condition('--conditions', '', '', 'choice', _IDEAL + ')',
              graph_help=_IDEAL + "; in real time with config/realtime.yaml's gains)",
              choices=CONDITIONS),
    Condition('--delay-periods', _PLANT, 'delay_periods', 'number', _DELAY,
              graph_help=_DELAY + " (in real time, on top of the host's own delay)"),
    Condition('--delay-from', 'simulator', 'delay_from', 'bag', 'replay the command delays a '
              "real-time bag measured, and the host's stalls as commands held over them",
              offline=True),
    Condition('--model-payload-kg', '/**', 'model_payload_kg', 'number', 'mass at the foot '
              "that the controller's model includes, kg (what is strapped to the foot, "
              'weighed)'),
    Condition('--model-weight-lb', '/**', 'model_weight_lb', 'number', "weight of the "
              "controller's model subject, lb (Eqs 1-21): the person the model is of",
              subject='weight_height', subject_param='model_subject',
              together='--model-height-in'),
    Condition('--model-height-in', '/**', 'model_height_in', 'number',
              "height of the controller's model subject, in", subject='weight_height',
              subject_param='model_subject'),
    Condition('--omega-brk', '/**', 'friction_omega_brk', 'number', 'friction breakaway '
              "velocity the controller's tau_f assumes, rad/s"),
    Condition('--omega-brk-scale', _PLANT, 'omega_brk_scale', 'number',
              "the plant friction's breakaway velocity / the controller's"),
    Condition('--plant-weight-lb', _PLANT, 'plant_weight_lb', 'number',
              "plant subject's weight, lb (Eqs 1-21)", subject='weight_height',
              together='--plant-height-in'),
    Condition('--plant-height-in', _PLANT, 'plant_height_in', 'number',
              "plant subject's height, in", subject='weight_height'),
    Condition('--plant-engine', _PLANT, 'engine', 'choice', "the plant's physics: builtin "
              '(default) or mujoco, MuJoCo built from the URDF (docs/hardware.md)',
              choices=ENGINE_NAMES),
    Condition('--plant-paper', _PLANT, 'plant_subject', 'switch', "plant subject: Table 5's",
              subject='paper'),
    Condition('--plant-model', _PLANT, 'plant_subject', 'switch',
              "plant subject: the controller's model subject", subject='model'),
    Condition('--payload-kg', _PLANT, 'payload_kg', 'number',
              'payload at the foot of the plant, kg'),
    Condition('--friction-scale', _PLANT, 'friction_scale', 'number',
              "plant friction / the model's"),
    Condition('--encoder-bits', _PLANT, 'encoder_bits', 'number',
              'absolute encoder bits per revolution (0: exact positions)'),
    Condition('--velocity-filter-hz', '/**', 'velocity_filter_hz', 'joints', 'velocity from '
              'the read positions, low-passed at this cutoff on every joint (0: the '
              "plant's exact velocity; a cutoff per joint: velocity_filter_hz in a --config "
              'file)'),
)

# the sections of the overrides, each there even when no flag sets it: callers add to /**
SECTIONS = tuple(dict.fromkeys([row.section for row in CONDITION_FLAGS if row.section]
                               + ['/**']))

# takes -> the add_argument keywords of a row, besides its help
_ARGUMENTS = {
    'number': lambda row: {'type': param_number(row.flag, row.section, row.param)},
    'joints': lambda row: {'type': param_number(row.flag, row.section, row.param)},
    'choice': lambda row: {'choices': row.choices},
    'switch': lambda row: {'action': 'store_true'},
    'files': lambda row: {'action': 'append', 'type': input_file(row.flag)},
    'bag': lambda row: {'metavar': 'BAG', 'type': mcap_file(row.flag)},
}


def add_condition_args(p, graph=False):
    """The condition flags: the condition set to start from and layered --config files, who
    the plant is, its friction, its sensors and the command delay; offline also a real-time
    bag's delays to replay. graph: for run and params, whose --delay-periods adds to the
    host's own delay in real time."""
    for row in CONDITION_FLAGS:
        if graph and row.offline:
            continue
        p.add_argument(row.flag, help=(row.graph_help or row.help) if graph else row.help,
                       **_ARGUMENTS[row.takes](row))


def _given(args, row):
    """The row's parsed value, None where the flag was not given (or the command lacks it)."""
    value = getattr(args, row.dest, None)
    return (value or None) if row.takes == 'switch' else value


def _check_together(args):
    by_flag = {row.flag: row for row in CONDITION_FLAGS}
    for row in CONDITION_FLAGS:
        if row.together:
            other = by_flag[row.together]
            mine, theirs = _given(args, row), _given(args, other)
            if (mine is None) != (theirs is None):
                raise ValueError(f'{row.flag} and {other.flag} must be given together '
                                 f'({row.flag}: {mine}, {other.flag}: {theirs})')


def condition_overrides(args):
    """{section: {name: value}} of the condition flags given on the command line, and of
    --controller where the command takes it."""
    _check_together(args)
    overrides = {section: {} for section in SECTIONS}
    for row in CONDITION_FLAGS:
        value = _given(args, row)
        if value is None or not row.section:
            continue
        if row.subject:
            overrides[row.section][row.subject_param] = row.subject
        if row.takes == 'joints':
            overrides[row.section][row.param] = [value] * N_JOINTS
        elif row.takes != 'switch':
            overrides[row.section][row.param] = value
    # --controller is not a condition flag (gains takes it too), but it sets a parameter
    if getattr(args, 'controller', None) is not None:
        overrides['/**']['controller'] = args.controller
    return overrides

"""What several commands share: the subject options, the condition flags and the tables a run
prints."""
from exo_rmrctc.cli.args import input_file
from exo_rmrctc.cli.args import mcap_file
from exo_rmrctc.cli.args import param_number
from exo_rmrctc.config import CONDITIONS
from exo_rmrctc.config import offline_files
from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.plants.engines import ENGINE_NAMES

__all__ = ['add_subject_args', 'subject_from', 'add_condition_args', 'add_controller_arg',
           'condition_overrides',
           'conditions_path', 'conditions_config', 'print_joint_table',
           'print_loops', 'print_coverage']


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


def plant_overrides(args):
    plant = {}
    if args.plant_weight_lb is not None or args.plant_height_in is not None:
        if args.plant_weight_lb is None or args.plant_height_in is None:
            raise ValueError(f'--plant-weight-lb and --plant-height-in must be given together '
                             f'(--plant-weight-lb: {args.plant_weight_lb}, --plant-height-in: '
                             f'{args.plant_height_in})')
        plant.update(plant_subject='weight_height', plant_weight_lb=args.plant_weight_lb,
                     plant_height_in=args.plant_height_in)
    if args.plant_paper:
        plant['plant_subject'] = 'paper'
    if args.plant_model:
        plant['plant_subject'] = 'model'
    for flag, name in (('plant_engine', 'engine'),
                       ('payload_kg', 'payload_kg'), ('friction_scale', 'friction_scale'),
                       ('omega_brk_scale', 'omega_brk_scale'), ('encoder_bits', 'encoder_bits')):
        if getattr(args, flag, None) is not None:
            plant[name] = getattr(args, flag)
    return plant


def condition_overrides(args):
    """{section: {name: value}} of the condition flags given on the command line."""
    overrides = {'plant_simulator': plant_overrides(args), 'simulator': {}, '/**': {}}
    if args.omega_brk is not None:
        overrides['/**']['friction_omega_brk'] = args.omega_brk
    if getattr(args, 'velocity_filter_hz', None) is not None:
        overrides['/**']['velocity_filter_hz'] = args.velocity_filter_hz
    if getattr(args, 'controller', None) is not None:
        overrides['/**']['controller'] = args.controller
    if getattr(args, 'model_payload_kg', None) is not None:
        overrides['/**']['model_payload_kg'] = args.model_payload_kg
    if getattr(args, 'delay_periods', None) is not None:
        overrides['plant_simulator']['delay_periods'] = args.delay_periods
    if getattr(args, 'delay_from', None) is not None:
        overrides['simulator']['delay_from'] = args.delay_from
    return overrides


def conditions_path(args):
    """The parameter files an offline command layers (exo_rmrctc.config.offline_files)."""
    return offline_files(args.conditions, args.config)


def conditions_config(args, shared=None):
    overrides = condition_overrides(args)
    overrides['/**'].update(shared or {})
    return load_config(conditions_path(args), overrides)


def add_controller_arg(p):
    """--controller: a control law of core.control.laws by name."""
    from exo_rmrctc.core.control.laws import KINDS
    p.add_argument('--controller', choices=list(KINDS),
                   help="the control law (default: the configuration's controller parameter: "
                        "rmrctc-observer in the realistic set, rmrctc, the paper's Eq 54, in "
                        'the ideal one); `exo-rmrctc controllers` lists them')


def add_condition_args(p, graph=False):
    """The condition flags: the condition set to start from and layered --config files, who
    the plant is, its friction, its sensors and the command delay; offline also a real-time
    bag's delays to replay. graph: for run and params, whose --delay-periods adds to the
    host's own delay in real time."""
    ideal = ("ideal (the built-in defaults: the plant is the controller's model, no delay, "
             'exact sensors' + ("; in real time with config/realtime.yaml's gains)" if graph
                                else ')'))
    p.add_argument('--config', action='append', type=input_file('--config'),
                   help='parameter YAML; repeat to layer files, a later one winning '
                        '(default: the --conditions set; with --conditions, on top of it)')
    p.add_argument('--conditions', choices=CONDITIONS,
                   help='realistic (default: config/realistic.yaml, docs/results.md) or '
                        + ideal)
    p.add_argument('--delay-periods',
                   type=param_number('--delay-periods', 'plant_simulator', 'delay_periods'),
                   help='base periods from a state to its command taking effect'
                        + (" (in real time, on top of the host's own delay)" if graph else ''))
    if not graph:
        p.add_argument('--delay-from', metavar='BAG', type=mcap_file('--delay-from'),
                       help='replay the command delays a real-time bag measured, and the '
                            "host's stalls as commands held over them")
    p.add_argument('--model-payload-kg',
                   type=param_number('--model-payload-kg', '/**', 'model_payload_kg'),
                   help="mass at the foot that the controller's model includes, kg (what is "
                        'strapped to the foot, weighed)')
    p.add_argument('--omega-brk', type=param_number('--omega-brk', '/**', 'friction_omega_brk'),
                   help="friction breakaway velocity the controller's tau_f assumes, rad/s")
    p.add_argument('--omega-brk-scale',
                   type=param_number('--omega-brk-scale', 'plant_simulator', 'omega_brk_scale'),
                   help="the plant friction's breakaway velocity / the controller's")
    p.add_argument('--plant-weight-lb',
                   type=param_number('--plant-weight-lb', 'plant_simulator', 'plant_weight_lb'),
                   help="plant subject's weight (Eqs 1-21)")
    p.add_argument('--plant-height-in',
                   type=param_number('--plant-height-in', 'plant_simulator', 'plant_height_in'),
                   help="plant subject's height")
    p.add_argument('--plant-engine', choices=ENGINE_NAMES,
                   help="the plant's physics: builtin (default) or mujoco, MuJoCo built from "
                        'the URDF (docs/hardware.md)')
    p.add_argument('--plant-paper', action='store_true', help="plant subject: Table 5's")
    p.add_argument('--plant-model', action='store_true',
                   help="plant subject: the controller's model subject")
    p.add_argument('--payload-kg',
                   type=param_number('--payload-kg', 'plant_simulator', 'payload_kg'),
                   help='payload at the foot of the plant, kg')
    p.add_argument('--friction-scale',
                   type=param_number('--friction-scale', 'plant_simulator', 'friction_scale'),
                   help="plant friction / the model's")
    p.add_argument('--encoder-bits',
                   type=param_number('--encoder-bits', 'plant_simulator', 'encoder_bits'),
                   help='absolute encoder bits per revolution (0: exact positions)')
    p.add_argument('--velocity-filter-hz',
                   type=param_number('--velocity-filter-hz', '/**', 'velocity_filter_hz'),
                   help='velocity from the read positions, low-passed at this cutoff (0: the '
                        "plant's exact velocity)")


def print_joint_table(data):
    print(f'{"joint":19s} {"max|e| deg":>10s} {"rms deg":>9s} {"peak tau":>9s} '
          f'{"peak fric":>9s}')
    for name, row in data['joints'].items():
        fric = row['peak_friction_nm']
        print(f'{name:19s} {row["max_abs_error_deg"]:10.4f} {row["rms_error_deg"]:9.4f} '
              f'{row["peak_torque_nm"]:9.2f} {fric if fric is None else round(fric, 3)!s:>9s}')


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
    coverage = data.get('recording', {})
    if coverage:
        print('recorded: ' + '; '.join(
            f'{topic} {c["received"]} ({c["coverage"]})' for topic, c in coverage.items()))
    rows = data.get('rows_without_fresh_reference')
    if rows:
        print(f'{rows} state rows had no fresh reference or model sample (a gap in the '
              'recording): left out of the errors')

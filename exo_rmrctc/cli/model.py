"""`model`, `urdf` and `gains`: the leg and its loops."""
import sys

import numpy as np

from exo_rmrctc.cli.args import add_command
from exo_rmrctc.cli.args import GAINS_MAX_DELAY
from exo_rmrctc.cli.args import input_file
from exo_rmrctc.cli.args import number
from exo_rmrctc.cli.args import plugin_name
from exo_rmrctc.cli.common import add_controller_arg
from exo_rmrctc.cli.common import add_subject_args
from exo_rmrctc.cli.common import conditions_path
from exo_rmrctc.cli.common import subject_from
from exo_rmrctc.cli.common import warn_idle_gains
from exo_rmrctc.config import CONDITIONS
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.model.kinematics import JOINTS
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.urdf import ASSIGNMENTS
from exo_rmrctc.core.model.urdf import COMMAND_INTERFACE
from exo_rmrctc.core.model.urdf import LIVENESS_GPIOS
from exo_rmrctc.core.model.urdf import MOCK_HARDWARE
from exo_rmrctc.core.model.urdf import ros2_control_from
from exo_rmrctc.core.model.urdf import STATE_INTERFACES
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import joint_friction
from exo_rmrctc.core.run_setup import trajectory_from
from exo_rmrctc.core.tuning import stability


def cmd_model(args):
    subject = subject_from(args)
    model = LowerLimbModel(subject)
    print(f'subject: {subject.label}')
    print(f'{"segment":8s} {"mass kg":>8s} {"length m":>9s} {"com m":>7s} '
          f'{"I_long":>9s} {"I_ml":>9s} {"I_other":>9s}  (kg m^2, about the CoM)')
    for name, mass, length, com, i_long, i_ml, i_other in subject.segment_table():
        print(f'{name:8s} {mass:8.3f} {length:9.4f} {com:7.4f} '
              f'{i_long:9.5f} {i_ml:9.5f} {i_other:9.5f}')
    print(f'ankle height A_g: {subject.ankle_height:.4f} m; leg mass {model.total_mass():.3f} kg')
    q0 = np.zeros(7)
    foot = model.forward_kinematics(q0)[-1][:3, 3]
    print(f'sole point (frame 7) at q = 0: {np.array2string(foot, precision=4)} m')
    eig = np.linalg.eigvalsh(model.mass_matrix(q0))
    print(f'M(0) eigenvalues: {eig.min():.5f} .. {eig.max():.4f} kg m^2')
    lower, upper = position_limits()
    print(f'{"joint":20s} {"M_ii(0)":>9s} {"G(hip 90)":>10s} {"q range deg":>16s}')
    hip90 = np.zeros(7)
    hip90[1] = np.pi / 2
    g90 = model.gravity(hip90)
    m_diag = np.diag(model.mass_matrix(q0))
    for i, joint in enumerate(JOINTS):
        rng = f'{np.degrees(lower[i]):.0f} .. {np.degrees(upper[i]):.0f}'
        print(f'{joint.name:20s} {m_diag[i]:9.5f} {g90[i]:10.3f} {rng:>16s}')
    return 0


def cmd_urdf(args):
    config = load_config()
    shared = config['/**']
    subject = subject_from(args)
    # the joints' friction as the configuration's rule gives it for this person (without
    # what the foot carries) on the default trajectory: the <dynamics> of each joint
    person = LowerLimbModel(subject_from(args, payload=False))
    friction = joint_friction(person, trajectory_from(shared), shared)
    # the options on top of the --ros2-control file, each named as typed in its errors
    ros2_control = ros2_control_from(args.ros2_control, [
        ('hardware_plugin', '--hardware-plugin', args.hardware_plugin),
        ('hardware_params', '--hardware-param', args.hardware_params),
        ('joint_params', '--joint-param', args.joint_params),
        ('gear_ratios', '--gear-ratio', args.gear_ratios),
        ('initial_state', '--initial-state', args.initial_state),
        ('initial_command', '--initial-command', args.initial_command),
        ('prefix', '--prefix', args.prefix),
        ('liveness_gpio', '--no-liveness-gpio', False if args.no_liveness_gpio else None)])
    text = LowerLimbModel(subject).to_urdf(
        effort_limit=config['plant_simulator']['effort_limit'], friction=friction,
        ros2_control=ros2_control)
    if args.output:
        with open(args.output, 'w') as f:
            f.write(text)
        print(f'wrote {args.output}', file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def cmd_controllers(_args):
    from exo_rmrctc.core.control.laws import LAWS
    from exo_rmrctc.core.control.laws import PAPER
    from exo_rmrctc.core.control.laws import RECOMMENDED
    for law in LAWS.values():
        note = (" (the paper's; the ideal set's default)" if law.name == PAPER else
                " (the realistic set's default)" if law.name == RECOMMENDED else '')
        gains = ', '.join(f'{g or "-"}' for g in law.gains)
        print(f'{law.name}{note}: {law.summary}\n    gains: joint_controller {gains} '
              f'({law.gain_units}); model every '
              + ('base period' if law.base_rate else 'model_rate_ratio base periods'))
    return 0


def cmd_gains(args):
    import yaml

    from exo_rmrctc.analysis import gain_report
    from exo_rmrctc.cli.progress import ProgressLine
    from exo_rmrctc.core.tuning import progress
    config = warn_idle_gains(load_config(conditions_path(args),
                                         {'/**': {'controller': args.controller}}
                                         if args.controller else None))
    line = ProgressLine('gains --design' if args.design else 'gains')
    try:
        with progress.reporting(line):
            if args.design:
                designed = gain_report.designed(config, args.delay)
            else:
                lines, stable = gain_report.report(config, args.delay)
    finally:
        line.close()
    if args.design:
        doc = {node: {'ros__parameters': values} for node, values in designed.items()}
        sys.stdout.write(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None,
                                        width=99))
        return 0
    if args.poles:
        lines += gain_report.pole_lines(config)
    print('\n'.join(lines))
    return 1 if (args.check and not stable) else 0


def add_parsers(sub):
    p = add_command(
        sub, 'model', "print the subject's segment table and model key numbers",
        ['exo-rmrctc model --paper', 'exo-rmrctc model --weight-lb 150 --height-in 65',
         'exo-rmrctc model --weight-lb 150 --height-in 65 --payload-kg 2'],
        description="The leg of a subject from the paper's anthropometry (Eqs 1-21): each "
        "segment's mass, length, centre of mass and inertias, the ankle height, the foot's "
        'position at q = 0, the mass matrix and gravity at two poses, the range of motion. '
        "Without --weight-lb and --height-in: Table 5's subject.")
    add_subject_args(p)
    p.set_defaults(func=cmd_model)
    p = add_command(
        sub, 'urdf', 'write the URDF of the leg',
        ['exo-rmrctc urdf -o leg.urdf', 'exo-rmrctc urdf --weight-lb 150 --height-in 65 '
         '--hardware-plugin my_driver/ExoSystem -o leg.urdf',
         'exo-rmrctc urdf --ros2-control config/ros2_control_example.yaml -o leg.urdf',
         'exo-rmrctc urdf --hardware-plugin my_driver/ExoSystem --hardware-param '
         'can_interface=can0 --joint-param knee_flexion/node_id=4 --gear-ratio '
         'knee_flexion=100 --initial-state knee_flexion/position=0 --prefix left_ -o leg.urdf'],
        description="The URDF of a subject's leg: the same frames, masses and inertias as "
        "the model, z-up (REP-103), with viewer geometry, each joint's limits and "
        '<dynamics> (its friction) and a <ros2_control> block for a controller manager: '
        "the hardware plugin and its <param>s, the joints' interfaces, <param>s and initial "
        'values, a SimpleTransmission per geared joint, and the liveness GPIOs. A YAML file '
        '(--ros2-control) holds the same as the options, which win over it; JOINT is a '
        "joint's name without --prefix (docs/model.md, docs/hardware.md).")
    add_subject_args(p)
    p.add_argument('-o', '--output', help='file to write (default: stdout)')
    p.add_argument('--ros2-control', metavar='FILE', type=input_file('--ros2-control'),
                   help='YAML file of the <ros2_control> block: a mapping of hardware_plugin, '
                        'hardware_params, joint_params, gear_ratios, initial_state, '
                        'initial_command, prefix and liveness_gpio, as the options below '
                        'give them (config/ros2_control_example.yaml)')
    p.add_argument('--hardware-plugin', metavar='PLUGIN',
                   type=plugin_name('--hardware-plugin'),
                   help="the <ros2_control> block's hardware plugin (default: the file's, "
                        f"else {MOCK_HARDWARE}; a driver's own for the real leg, "
                        'docs/hardware.md)')
    p.add_argument('--hardware-param', dest='hardware_params', action='append',
                   metavar=ASSIGNMENTS['hardware_params'],
                   help="a <param> of the block's <hardware>, for its plugin (repeatable)")
    p.add_argument('--joint-param', dest='joint_params', action='append',
                   metavar=ASSIGNMENTS['joint_params'],
                   help='a <param> of a joint of the block, for the plugin (repeatable)')
    p.add_argument('--gear-ratio', dest='gear_ratios', action='append',
                   metavar=ASSIGNMENTS['gear_ratios'],
                   help='a <transmission> of the joint (transmission_interface/'
                        'SimpleTransmission) of this mechanical_reduction, motor turns per '
                        'joint turn, > 0 (repeatable)')
    p.add_argument('--initial-state', action='append', metavar=ASSIGNMENTS['initial_state'],
                   help="the initial_value of a joint's state interface, "
                        f'{", ".join(STATE_INTERFACES)} (without one: NaN; repeatable)')
    p.add_argument('--initial-command', action='append',
                   metavar=ASSIGNMENTS['initial_command'],
                   help=f"the initial_value of a joint's {COMMAND_INTERFACE} command "
                        'interface (without one: NaN, which the driver answers with the safe '
                        'torque until a controller writes; repeatable)')
    p.add_argument('--prefix',
                   help="put before every link and joint name, the block's joints too (e.g. "
                        "left_); the graph's joints and config/ros2_controllers.yaml must "
                        'then name the prefixed joints (default: none)')
    gpios = ', '.join(f'{gpio}/{interface}' for gpio, _tag, interface in LIVENESS_GPIOS)
    p.add_argument('--no-liveness-gpio', action='store_true',
                   help=f'leave out the liveness GPIOs ({gpios}; docs/hardware.md, Liveness): '
                        'the driver then cannot tell a dead controller behind a '
                        'JointGroupEffortController, which keeps writing its last torque')
    p.set_defaults(func=cmd_urdf)
    p = add_command(
        sub, 'controllers', 'the control laws a run chooses by name (--controller, or the '
        'controller parameter)', ['exo-rmrctc controllers'],
        description='Each control law by the name --controller and the controller parameter '
        'take: what it is, the joint_controller parameters that hold its gains, their units, '
        'and the rate of its reference model; which law each condition set runs by default.')
    p.set_defaults(func=cmd_controllers)
    p = add_command(
        sub, 'gains', 'discrete closed-loop poles and margins of the loops',
        ['exo-rmrctc gains --check', 'exo-rmrctc gains --controller rmrctc --conditions ideal',
         'exo-rmrctc gains my_experiment.yaml --check',
         'exo-rmrctc gains --design --controller ctc > ctc_gains.yaml'],
        description="The controller's loops as the sampled loops they are (docs/gains.md): "
        'for every pose of the range of motion, subjects of 150-200 lb and 50-75 in, payloads '
        'and command delays up to --delay, the largest closed-loop pole |z| (stable below 1) '
        'and the factors on the gains that keep every case stable. --check exits 1 and lists '
        'every unstable case; --design prints gains designed for these loops as parameter '
        'YAML, to layer with --config. Both take one or two minutes, with their progress on '
        'stderr.')
    p.add_argument('config', nargs='*', type=input_file('CONFIG'),
                   help='parameter YAML files, layered on top of the --conditions set '
                        '(realistic unless --conditions ideal)')
    p.add_argument('--conditions', choices=CONDITIONS,
                   help='realistic (default: config/realistic.yaml) or ideal (built-in defaults)')
    p.add_argument('--design', action='store_true',
                   help='print gains designed for the sampled loops, as parameter YAML')
    p.add_argument('--check', action='store_true',
                   help='exit 1 if a loop of the controller is unstable anywhere in the range '
                        'of motion (every such pose is listed)')
    p.add_argument('--poles', action='store_true', help="also print every loop's poles")
    add_controller_arg(p)
    p.add_argument('--delay', type=number('--delay', int, 0, GAINS_MAX_DELAY),
                   help=f'worst command delay, base periods, to check or design for (default: '
                        f"the configuration's delay_periods; config/realtime.yaml is designed "
                        f'for {stability.REALTIME_DELAY})')
    p.set_defaults(func=cmd_gains)

"""`exo-rmrctc`: command-line entry point. Each subcommand is a thin shell over the core."""
import argparse
import os
import sys
import time

import numpy as np

from exo_rmrctc.config import CONDITIONS
from exo_rmrctc.config import graph_files
from exo_rmrctc.config import offline_files
from exo_rmrctc.core import gains
from exo_rmrctc.core.anthropometry import Subject
from exo_rmrctc.core.dynamics import LowerLimbModel
from exo_rmrctc.core.kinematics import JOINTS
from exo_rmrctc.core.kinematics import position_limits


def _add_subject_args(parser):
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--paper', action='store_true',
                       help="Table 5's subject (default when no weight/height is given)")
    group.add_argument('--weight-lb', type=float, help='body weight, lb (Eqs 1-21)')
    parser.add_argument('--height-in', type=float, help='body height, in (with --weight-lb)')
    parser.add_argument('--payload-kg', type=float, default=0.0,
                        help='point mass at the foot CoM, kg')


def _subject(args):
    if args.weight_lb is not None or args.height_in is not None:
        if args.weight_lb is None or args.height_in is None:
            raise SystemExit('error: --weight-lb and --height-in go together')
        subject = Subject.from_weight_height(weight_lb=args.weight_lb, height_in=args.height_in)
    else:
        subject = Subject.paper()
    return subject.with_payload(args.payload_kg)


def cmd_model(args):
    subject = _subject(args)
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
    text = LowerLimbModel(_subject(args)).to_urdf()
    if args.output:
        with open(args.output, 'w') as f:
            f.write(text)
        print(f'wrote {args.output}', file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def _config(path, overrides=None):
    from exo_rmrctc.core.params import load_config
    return load_config(path, overrides)


def cmd_gains(args):
    import yaml

    from exo_rmrctc.analysis import gain_report
    config = _config(_conditions_path(args))
    if args.design:
        doc = {node: {'ros__parameters': values}
               for node, values in gain_report.designed(config, args.delay).items()}
        sys.stdout.write(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None,
                                        width=99))
        return 0
    lines, stable = gain_report.report(config, args.delay)
    if args.poles:
        lines += gain_report.pole_lines(config)
    print('\n'.join(lines))
    return 1 if (args.check and not stable) else 0


def _plant_overrides(args):
    plant = {}
    if args.plant_weight_lb is not None or args.plant_height_in is not None:
        if args.plant_weight_lb is None or args.plant_height_in is None:
            raise SystemExit('error: --plant-weight-lb and --plant-height-in go together')
        plant.update(plant_subject='weight_height', plant_weight_lb=args.plant_weight_lb,
                     plant_height_in=args.plant_height_in)
    if args.plant_paper:
        plant['plant_subject'] = 'paper'
    if args.plant_model:
        plant['plant_subject'] = 'model'
    for flag, name in (('payload_kg', 'payload_kg'), ('friction_scale', 'friction_scale'),
                       ('omega_brk_scale', 'omega_brk_scale'), ('encoder_bits', 'encoder_bits'),
                       ('velocity_filter_hz', 'velocity_filter_hz')):
        if getattr(args, flag, None) is not None:
            plant[name] = getattr(args, flag)
    return plant


def _condition_overrides(args):
    """{section: {name: value}} of the condition flags given on the command line."""
    overrides = {'plant_simulator': _plant_overrides(args), 'simulator': {}, '/**': {}}
    if args.omega_brk is not None:
        overrides['/**']['friction_omega_brk'] = args.omega_brk
    if getattr(args, 'delay_periods', None) is not None:
        overrides['simulator']['delay_periods'] = args.delay_periods
    if getattr(args, 'delay_from', None) is not None:
        overrides['simulator']['delay_from'] = args.delay_from
    return overrides


def _conditions_path(args):
    """The parameter files an offline command layers (exo_rmrctc.config.offline_files)."""
    return offline_files(args.conditions, args.config)


def _conditions_config(args, shared=None):
    overrides = _condition_overrides(args)
    overrides['/**'].update(shared or {})
    return _config(_conditions_path(args), overrides)


def _add_plant_args(p, offline=True):
    """The condition flags: who the plant is, its friction, its sensors; offline also the
    command delay, the condition set to start from and layered --config files (the graph's
    commands keep their own --config and real delays)."""
    if offline:
        p.add_argument('--config', action='append',
                       help='parameter YAML; repeat to layer files, a later one winning '
                            '(default: the --conditions set; with --conditions, on top of it)')
        p.add_argument('--conditions', choices=CONDITIONS,
                       help='realistic (default: config/realistic.yaml, docs/results.md) or '
                            "ideal (the built-in defaults: the plant is the controller's "
                            'model, no delay, exact sensors)')
        p.add_argument('--delay-periods', type=int,
                       help='base periods from a state to its command taking effect')
        p.add_argument('--delay-from', metavar='BAG',
                       help='replay the state-to-command delays a real-time bag measured')
    p.add_argument('--omega-brk', type=float,
                   help="friction breakaway velocity the controller's tau_f assumes, rad/s")
    p.add_argument('--omega-brk-scale', type=float,
                   help="the plant friction's breakaway velocity / the controller's")
    p.add_argument('--plant-weight-lb', type=float, help="plant subject's weight (Eqs 1-21)")
    p.add_argument('--plant-height-in', type=float, help="plant subject's height")
    p.add_argument('--plant-paper', action='store_true', help="plant subject: Table 5's")
    p.add_argument('--plant-model', action='store_true',
                   help="plant subject: the controller's model subject")
    p.add_argument('--payload-kg', type=float, help='payload at the foot of the plant, kg')
    p.add_argument('--friction-scale', type=float, help="plant friction / the model's")
    p.add_argument('--encoder-bits', type=int,
                   help='absolute encoder bits per revolution (0: exact positions)')
    p.add_argument('--velocity-filter-hz', type=float,
                   help='velocity from the read positions, low-passed at this cutoff (0: the '
                        "plant's exact velocity)")


def cmd_simulate(args):
    import pathlib
    import time

    from exo_rmrctc.analysis.metrics import write_summary
    from exo_rmrctc.analysis.plots import figures
    from exo_rmrctc.config import load_setup
    from exo_rmrctc.core.setup import plant_description
    from exo_rmrctc.core.simulator import simulate
    from exo_rmrctc.io.run_bag import write_run
    shared = {'scenario': args.scenario}
    if args.scenario == 'csv':
        if not args.csv_path:
            raise SystemExit('error: --scenario csv needs --csv-path')
        shared['csv_path'] = args.csv_path
    config = _conditions_config(args, shared)
    start = time.perf_counter()
    setup = load_setup(config)
    result = simulate(setup, args.controller, duration=args.duration)
    wall = time.perf_counter() - start
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_run(result, out / 'run.mcap', robot_description=plant_description(setup))
    data = write_summary(result, out / 'summary.json')
    if not args.no_figures:
        figures(result, out)
    print(f'{args.controller} on {args.scenario}: {result.duration:.1f} s simulated in '
          f'{wall:.2f} s ({result.duration / wall:.0f}x real time); wrote {out}/')
    _print_joint_table(data)
    return 0


def _print_joint_table(data):
    print(f'{"joint":19s} {"max|e| deg":>10s} {"rms deg":>9s} {"peak tau":>9s} '
          f'{"peak fric":>9s}')
    for name, row in data['joints'].items():
        fric = row['peak_friction_nm']
        print(f'{name:19s} {row["max_abs_error_deg"]:10.4f} {row["rms_error_deg"]:9.4f} '
              f'{row["peak_torque_nm"]:9.2f} {fric if fric is None else round(fric, 3)!s:>9s}')


def cmd_robustness(args):
    import pathlib

    from exo_rmrctc.analysis import robustness
    from exo_rmrctc.core.kinematics import JOINT_NAMES
    scenarios = robustness.SCENARIOS if args.scenario == 'both' else (args.scenario,)
    path, overrides = _conditions_path(args), _condition_overrides(args)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.samples:
        start = time.perf_counter()
        try:
            records = robustness.monte_carlo(
                out / 'monte_carlo.jsonl', args.samples, path, overrides, scenarios,
                args.controller, processes=args.processes, scheduler=args.scheduler,
                seed=args.seed, progress=not args.quiet, duration=args.duration)
        except ValueError as exc:
            raise SystemExit(f'error: {exc}') from None
        wall = time.perf_counter() - start
        text = robustness.mc_summary(records, JOINT_NAMES)
        (out / 'monte_carlo.md').write_text(text)
        print(text)
        print(f'{args.samples} samples ({len(scenarios)} scenario runs each) in {wall:.1f} s '
              f'wall; wrote {out}/monte_carlo.jsonl, monte_carlo.md')
        return 0
    from exo_rmrctc.analysis.plots import histograms
    study = robustness.run_study(path, overrides, scenarios=scenarios,
                                 controller=args.controller, processes=args.processes,
                                 progress=not args.quiet)
    (out / 'table7.md').write_text(study.table_markdown())
    (out / 'table7.csv').write_text(study.table_csv())
    figures = histograms(study, out)
    print(study.table_markdown())
    runs = sum(len(v) for sweeps in study.errors.values() for v in sweeps.values())
    print(f'{runs} runs in {study.wall_s:.1f} s wall; wrote {out}/table7.md, table7.csv, '
          + ', '.join(f.name for f in figures))
    return 0


def cmd_compare(args):
    from exo_rmrctc.analysis.paper_comparison import comparison
    from exo_rmrctc.analysis.paper_comparison import markdown
    from exo_rmrctc.core.kinematics import JOINT_NAMES
    print(markdown(comparison(_conditions_path(args), _condition_overrides(args)),
                   JOINT_NAMES))
    return 0


def cmd_results(args):
    import pathlib

    from exo_rmrctc.analysis import results
    start = time.perf_counter()
    blocks = results.generate(processes=args.processes, progress=not args.quiet)
    wall = time.perf_counter() - start
    path = pathlib.Path(args.check or args.update) if (args.check or args.update) else None
    if path is None:
        for name in results.BLOCKS:
            print(f'<!-- generated: {name} -->\n{blocks[name]}\n<!-- end: {name} -->\n')
    elif args.update:
        path.write_text(results.update(path.read_text(), blocks))
        print(f'updated {path} ({len(blocks)} blocks, {wall:.0f} s)')
    else:
        differ = results.stale(path.read_text(), blocks)
        if differ:
            print(f'{path}: stale blocks: {", ".join(differ)} (exo-rmrctc results --update '
                  f'{path})')
            return 1
        print(f'{path}: every generated block is current ({wall:.0f} s)')
    return 0


def _graph_config(args):
    """(config, duration) of a graph run: --config or the built-in defaults (real time:
    config/realtime.yaml), with the scenario, the clock and the plant's condition flags
    asked for."""
    from exo_rmrctc.core.setup import trajectory_from
    shared = {'scenario': args.scenario, 'lockstep': bool(args.sim_time)}
    config_path = graph_files(args.config, args.sim_time)
    overrides = _condition_overrides(args)
    overrides['/**'].update(shared)
    config = _config(config_path, overrides)
    duration = args.duration
    if duration is None:
        duration = trajectory_from(config['/**']).duration + (0.0 if args.sim_time else 0.5)
    if args.sim_time:
        overrides['plant_simulator']['duration_s'] = duration
        config = _config(config_path, overrides)
    return config, duration


def cmd_params(args):
    import pathlib
    config, _duration = _graph_config(args)
    text = config.to_yaml()
    if args.output:
        pathlib.Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_run(args):
    import pathlib

    from exo_rmrctc.analysis.report import report
    from exo_rmrctc.graph.launcher import COMPOSED
    from exo_rmrctc.graph.launcher import local_groups
    from exo_rmrctc.graph.launcher import run_graph
    from exo_rmrctc.graph.launcher import SEPARATE
    from exo_rmrctc.io.graph import graph_names
    remote = tuple(n for n in (args.remote or '').split(',') if n)
    unknown = [n for n in remote if n not in graph_names()]
    if unknown or len(set(remote)) != len(remote) or len(remote) == len(graph_names()):
        raise SystemExit(f'error: --remote must name some of {", ".join(graph_names())}, '
                         f'each once, not all (remote: {args.remote})')
    config, duration = _graph_config(args)
    out = pathlib.Path(args.out) if args.out else pathlib.Path(args.bag).with_suffix('')
    bag, info = run_graph(config, out, args.bag, duration, lockstep=args.sim_time,
                          domain_id=args.domain_id, discovery_range=args.discovery_range.upper(),
                          groups=local_groups(SEPARATE if args.separate else COMPOSED, remote),
                          remote=remote)
    data, diag = report(bag, out, with_figures=not args.no_figures)
    print(f'bag: {bag}; report: {out}/summary.json and figures; node logs: {out}/logs/')
    _print_joint_table(data)
    _print_loops(diag)
    _print_coverage(data)
    for name in info.codes:
        cpu = info.cpu_s.get(name)
        print(f'process {name}: RSS {info.memory.get(name) or 0:.0f} MiB, '
              + (f'{cpu / info.wall_s:.2f} cores over the run, ' if cpu is not None else '')
              + f'exit {info.codes[name]}')
    bad = {name: code for name, code in info.codes.items() if code not in (0, -2)}
    if bad:
        print(f'error: nodes exited uncleanly: {bad}', file=sys.stderr)
        return 1
    return 0


def _print_loops(diag):
    keys = ('mode', 'rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms',
            'on_time_fraction', 'overruns', 'skipped', 'state_to_command_p50_ms',
            'state_rate_hz', 'state_period_p99_ms', 'rejected_messages', 'safe_mode_entries',
            'command_timeouts', 'following_error_faults')
    for name in sorted(diag):
        values = diag[name]
        if name == 'recorder':
            continue                     # its counts are the coverage below
        print(f'{name}: ' + ', '.join(f'{k} {values[k]}' for k in keys if k in values))


def _print_coverage(data):
    coverage = data.get('recording', {})
    if coverage:
        print('recorded: ' + '; '.join(
            f'{topic} {c["received"]} ({c["coverage"]})' for topic, c in coverage.items()))
    rows = data.get('rows_without_fresh_reference')
    if rows:
        print(f'{rows} state rows had no fresh reference or model sample (a gap in the '
              'recording): left out of the errors')


def cmd_report(args):
    from exo_rmrctc.analysis.report import report
    data, diag = report(args.bag, args.out, with_figures=not args.no_figures)
    print(f'wrote {args.out}/summary.json' + ('' if args.no_figures else ' and figures'))
    _print_joint_table(data)
    _print_loops(diag)
    _print_coverage(data)
    return 0


def cmd_recover(args):
    from exo_rmrctc.io.mcap_ros2 import recover
    n = recover(args.bag, args.out)
    print(f'wrote {args.out}: {n} messages recovered from {args.bag}')
    return 0


def cmd_estop(args):
    """Publish /exo/estop (latched) or call every node's ~/reset_estop."""
    import time

    import rclpy
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    from exo_rmrctc.graph.launcher import ros_environment
    from exo_rmrctc.io import topics
    from exo_rmrctc.io.graph import offering
    from exo_rmrctc.ros.estop import ESTOP_QOS
    env = ros_environment(args.domain_id)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    rclpy.init(args=None)
    node = rclpy.create_node('exo_rmrctc_estop')
    code = 0
    try:
        if args.action in ('on', 'off'):
            pub = node.create_publisher(Bool, topics.ESTOP, ESTOP_QOS)
            end = time.monotonic() + args.wait
            while time.monotonic() < end and pub.get_subscription_count() == 0:
                rclpy.spin_once(node, timeout_sec=0.05)
            pub.publish(Bool(data=args.action == 'on'))
            print(f'{topics.ESTOP}: {args.action == "on"} '
                  f'({pub.get_subscription_count()} subscribers)')
            end = time.monotonic() + 0.5          # latched: let the subscribers take it
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
        else:
            for name in offering(topics.RESET_ESTOP):
                client = node.create_client(Trigger, f'/{name}/{topics.RESET_ESTOP}')
                if not client.wait_for_service(timeout_sec=args.wait):
                    print(f'{name}: no ~/reset_estop service')
                    code = 1
                    continue
                future = client.call_async(Trigger.Request())
                rclpy.spin_until_future_complete(node, future, timeout_sec=args.wait)
                result = future.result()
                print(f'{name}: {result.message if result else "no answer"}')
                code |= 0 if result and result.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def build_parser():
    parser = argparse.ArgumentParser(prog='exo-rmrctc', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('model', help="print the subject's segment table and model key numbers")
    _add_subject_args(p)
    p.set_defaults(func=cmd_model)
    p = sub.add_parser('urdf', help='write the URDF of the leg')
    _add_subject_args(p)
    p.add_argument('-o', '--output', help='file to write (default: stdout)')
    p.set_defaults(func=cmd_urdf)
    p = sub.add_parser('gains', help='discrete closed-loop poles and margins of the loops')
    p.add_argument('config', nargs='*',
                   help='parameter YAML files, layered (default: the --conditions set; with '
                        '--conditions, on top of it)')
    p.add_argument('--conditions', choices=CONDITIONS,
                   help='realistic (default: config/realistic.yaml) or ideal (built-in defaults)')
    p.add_argument('--design', action='store_true',
                   help='print gains designed for the sampled loops, as parameter YAML')
    p.add_argument('--check', action='store_true',
                   help='exit 1 if an RMRCTC loop is unstable anywhere in the range of motion '
                        '(every such pose is listed)')
    p.add_argument('--poles', action='store_true', help="also print every loop's poles")
    p.add_argument('--delay', type=int,
                   help=f'worst command delay, base periods, to check or design for (default: '
                        f"the configuration's delay_periods; config/realtime.yaml is designed "
                        f'for {gains.REALTIME_DELAY})')
    p.set_defaults(func=cmd_gains)
    p = sub.add_parser('simulate', help='offline run: bag, summary.json and figures')
    p.add_argument('--scenario', default='sequential',
                   choices=['sequential', 'simultaneous', 'csv'])
    p.add_argument('--csv-path', help='trajectory CSV for --scenario csv (time, 7 positions)')
    p.add_argument('--controller', default='rmrctc', choices=['rmrctc', 'mrctc', 'ctc'])
    p.add_argument('--duration', type=float, help='s (default: the whole trajectory)')
    p.add_argument('--out', default='out/simulate', help='output folder')
    p.add_argument('--no-figures', action='store_true')
    _add_plant_args(p)
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser('robustness', help='Section 6: one factor at a time (Table 7), or a '
                       'Monte Carlo over all of them')
    p.add_argument('--scenario', default='both', choices=['both', 'sequential', 'simultaneous'])
    p.add_argument('--controller', default='rmrctc', choices=['rmrctc', 'mrctc', 'ctc'])
    p.add_argument('--processes', type=int, default=2, help='local worker processes')
    p.add_argument('--samples', type=int, default=0,
                   help='Monte Carlo: this many samples of subject, payload, friction and delay '
                        'at once; written as they come to OUT/monte_carlo.jsonl, and a run '
                        'given the same OUT resumes')
    p.add_argument('--seed', type=int, default=0, help='Monte Carlo seed')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='Monte Carlo on a dask.distributed cluster (tcp://host:8786) instead '
                        'of local processes')
    p.add_argument('--duration', type=float, help='Monte Carlo: s of each scenario (default: '
                   'all of it)')
    p.add_argument('--out', default='out/robustness')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    _add_plant_args(p)
    p.set_defaults(func=cmd_robustness)
    p = sub.add_parser('compare', help='Section 5 side by side with the paper (all controllers)')
    _add_plant_args(p)
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser('results', help='every figure docs/results.md quotes, computed afresh')
    group = p.add_mutually_exclusive_group()
    group.add_argument('--update', metavar='FILE', help="rewrite FILE's generated blocks")
    group.add_argument('--check', metavar='FILE',
                       help='exit 1 if a generated block of FILE is not what the code gives')
    p.add_argument('--processes', type=int, default=2)
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=cmd_results)
    p = sub.add_parser('run', help='the ROS 2 node graph, bagged (one container process, or '
                       'each node its own)')
    p.add_argument('--scenario', default='sequential',
                   choices=['sequential', 'simultaneous', 'csv'])
    p.add_argument('--duration', type=float, help='s (default: the trajectory, +0.5 s real time)')
    p.add_argument('--bag', required=True, help='MCAP file to record')
    p.add_argument('--sim-time', action='store_true', help='lockstep simulation time')
    p.add_argument('--config', help='parameter YAML (default: built-in defaults)')
    p.add_argument('--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', 0)))
    p.add_argument('--discovery-range', default='localhost',
                   choices=['localhost', 'subnet', 'system_default'],
                   help='DDS discovery (default: this host only)')
    p.add_argument('--remote', metavar='NODE[,NODE...]',
                   help='nodes that run on another host (started there with `exo-rmrctc '
                   'params` output); this host runs the rest (docs/graph.md)')
    p.add_argument('--separate', action='store_true',
                   help='each node its own process (default: all in one container process)')
    p.add_argument('--out', help='report folder (default: beside the bag)')
    p.add_argument('--no-figures', action='store_true')
    _add_plant_args(p, offline=False)
    p.set_defaults(func=cmd_run)
    p = sub.add_parser('params', help="write the graph's parameter file, as `run` would use "
                       'it (for nodes started by hand or on another host)')
    p.add_argument('--scenario', default='sequential',
                   choices=['sequential', 'simultaneous', 'csv'])
    p.add_argument('--duration', type=float, help='s (default: the trajectory)')
    p.add_argument('--sim-time', action='store_true', help='lockstep simulation time')
    p.add_argument('--config', help='parameter YAML to start from (default: built-in defaults)')
    p.add_argument('-o', '--output', help='file to write (default: standard output)')
    _add_plant_args(p, offline=False)
    p.set_defaults(func=cmd_params)
    p = sub.add_parser('report', help='summary.json, figures and loop statistics of a bag')
    p.add_argument('bag')
    p.add_argument('--out', required=True)
    p.add_argument('--no-figures', action='store_true')
    p.set_defaults(func=cmd_report)
    p = sub.add_parser('recover', help='rewrite a bag whose recorder was killed as a complete '
                       'MCAP (every message up to the last complete chunk)')
    p.add_argument('bag')
    p.add_argument('out')
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser('estop', help='engage (on) or release (off) /exo/estop, or reset it '
                       'on every node once released (reset)')
    p.add_argument('action', choices=('on', 'off', 'reset'))
    p.add_argument('--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', 0)))
    p.add_argument('--wait', type=float, default=5.0, help='s to wait for the graph')
    p.set_defaults(func=cmd_estop)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())

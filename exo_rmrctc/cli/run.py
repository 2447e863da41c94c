"""`run` and `params`: the ROS 2 node graph."""
import os
import sys

from exo_rmrctc.cli.args import add_command
from exo_rmrctc.cli.args import DOMAIN_ID
from exo_rmrctc.cli.args import DURATION
from exo_rmrctc.cli.args import PORT
from exo_rmrctc.cli.common import add_controller_arg
from exo_rmrctc.cli.common import opened_bag
from exo_rmrctc.cli.common import print_coverage
from exo_rmrctc.cli.common import print_joint_table
from exo_rmrctc.cli.common import print_loops
from exo_rmrctc.cli.common import warn_idle_gains
from exo_rmrctc.cli.condition_flags import add_condition_args
from exo_rmrctc.cli.condition_flags import condition_overrides
from exo_rmrctc.config import conditions_line
from exo_rmrctc.config import graph_files
from exo_rmrctc.config import load_setup
from exo_rmrctc.core.params import load_config
from exo_rmrctc.io.live import DEFAULT_PORT

# s: the shortest span over which a figure per time (CPU per run, a rate) is printed
MIN_SPAN_S = 1.0


def _graph_config(args):
    """The configuration of a graph run: the condition set and --config files as
    exo_rmrctc.config.graph_files layers them, with the scenario, the clock, the duration, the
    controller and the condition flags asked for. The default duration is the configuration's
    duration_s, or else the trajectory's after the schedule's stagger between the plant's
    start and the trajectory's."""
    from exo_rmrctc.core.loops.schedule import schedule_from
    from exo_rmrctc.core.run_setup import trajectory_from
    config_path = graph_files(args.conditions, args.config, args.sim_time)
    overrides = condition_overrides(args)
    overrides['/**'].update(scenario=args.scenario, lockstep=bool(args.sim_time))
    config = load_config(config_path, overrides)
    duration = args.duration
    if duration is None:
        duration = config['/**']['duration_s'] or (trajectory_from(config['/**']).duration
                    + schedule_from(config['/**']).start_stagger_s)
    overrides['/**']['duration_s'] = duration
    return warn_idle_gains(load_config(config_path, overrides))


def cmd_params(args):
    import pathlib
    text = _graph_config(args).to_yaml()
    if args.output:
        pathlib.Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def _check_bag_path(bag, text, force):
    """Refuse a bag whose folder does not exist (the run would make it, wherever a typing
    slip points) and one that holds an earlier run, unless force: a run of the leg cannot be
    repeated."""
    if not bag.parent.is_dir():
        raise ValueError(f'--bag must be in an existing folder (--bag: {text})')
    if not os.access(bag.parent, os.W_OK):        # also a read-only mount, even for root
        raise ValueError(f'--bag must be in a folder this user can write (--bag: {text})')
    if bag.exists() and not force:
        raise ValueError(f'--bag must not be an earlier run; --force overwrites it '
                         f'(--bag: {text})')


def cmd_run(args):
    import pathlib

    from exo_rmrctc.analysis.report import report
    from exo_rmrctc.core.loops.schedule import schedule_from
    from exo_rmrctc.io.node_table import graph_names
    from exo_rmrctc.launcher.graph_run import check_respawn
    from exo_rmrctc.launcher.graph_run import COMPOSED
    from exo_rmrctc.launcher.graph_run import local_groups
    from exo_rmrctc.launcher.graph_run import run_graph
    from exo_rmrctc.launcher.graph_run import SEPARATE
    remote = tuple(n for n in (args.remote or '').split(',') if n)
    unknown = [n for n in remote if n not in graph_names()]
    if unknown or len(set(remote)) != len(remote) or len(remote) == len(graph_names()):
        raise ValueError(f'--remote must name some of {", ".join(graph_names())}, '
                         f'each once, not all (--remote: {args.remote})')
    config = _graph_config(args)
    _check_bag_path(pathlib.Path(args.bag), args.bag, args.force)
    print(conditions_line(load_setup(config)), flush=True)
    out = pathlib.Path(args.out) if args.out else pathlib.Path(args.bag).with_suffix('')
    groups = local_groups(SEPARATE if args.separate else COMPOSED, remote)
    respawn = tuple(n for n in (args.respawn or '').split(',') if n)
    check_respawn(respawn, groups, schedule_from(config['/**']))
    bag, info = run_graph(config, out, args.bag, domain_id=args.domain_id,
                          discovery_range=args.discovery_range.upper(), groups=groups,
                          remote=remote, respawn=respawn, live=args.live)
    # a bag the recorder could not finish (its disk full, its folder gone): said first, and
    # the run has failed, whatever the leg did
    why = info.errors.get('recorder', '')
    torn, damage = opened_bag(bag, partial=None, why=f'recorder: {why}' if why else '')
    data, diag = report(bag, out, with_figures=not args.no_figures, damage=damage,
                        run={'failed': info.failed or bool(torn), 'crashes': info.crashes,
                             'exit_codes': info.codes})
    print(f'bag: {bag}; report: {out}/summary.json and figures; node logs: {out}/logs/')
    print_joint_table(data)
    print_loops(diag)
    print_coverage(data)
    for name in info.codes:
        cpu = info.cpu_s.get(name)
        cores = (f'{cpu / info.wall_s:.2f} cores over the run, '
                 if cpu is not None and info.wall_s >= MIN_SPAN_S else
                 f'no CPU figure (the run lasted {info.wall_s:.2g} s, under {MIN_SPAN_S:g} s), '
                 if cpu is not None else '')
        live = (f'of which the live view {info.live_cpu_s / info.wall_s:.3f} cores, '
                if info.live_cpu_s is not None and 'live_view' in name.split('+')
                and info.wall_s >= MIN_SPAN_S else '')
        print(f'process {name}: RSS {info.memory.get(name) or 0:.0f} MiB, {cores}{live}'
              f'exit {info.codes[name]}')
    for crash in info.crashes:
        print(f'process {crash["process"]}: crashed ({crash["how"]}) {crash["at_s"]:.2f} s '
              f'into the run' + (', respawned' if crash['respawned'] else ''))
    bad = {name: code for name, code in info.codes.items() if code not in (0, -2)}
    if bad:
        print(f'error: nodes exited uncleanly: {bad}', file=sys.stderr)
    if info.crashes:
        print(f'error: the run failed: {len(info.crashes)} node process(es) crashed '
              f'(summary.json, "run")', file=sys.stderr)
    return 1 if info.failed or torn else 0


def add_parsers(sub):
    p = add_command(
        sub, 'run', 'the ROS 2 node graph, bagged (one container process, or each node its own)',
        ['exo-rmrctc run --scenario sequential --sim-time --bag out/r1.mcap',
         'exo-rmrctc run --scenario simultaneous --bag out/rt.mcap --live',
         'exo-rmrctc run --bag out/hw.mcap --remote plant_simulator',
         'exo-rmrctc run --bag out/r1.mcap --force --separate --respawn model_node'],
        description='The four nodes (trajectory_publisher, model_node, joint_controller, '
        'plant_simulator) and the recorder, in one container process unless --separate, on '
        'ROS 2 in real time or, with --sim-time, in lockstep with the simulated leg (as '
        'simulate, deterministically). Under the realistic set unless --conditions ideal (its '
        "first line says what runs). The bag is the run's record; its report (summary.json, "
        'figures, diagnostics.json, the node logs) goes beside it, and the command prints the '
        "errors, each loop's statistics, what was recorded and each process's CPU. The "
        "errors are measured on /joint_states, the encoders' reading.")
    p.add_argument('--scenario', default='sequential',
                   choices=['sequential', 'simultaneous', 'csv'],
                   help="the protocol: the paper's sequential or simultaneous trajectory, or a "
                        'CSV (its csv_path parameter, in a --config file)')
    p.add_argument('--duration', type=DURATION,
                   help='s (default: the trajectory, +0.5 s real time)')
    p.add_argument('--bag', required=True,
                   help='MCAP file to record, in an existing folder; its report goes beside '
                        'it (--out)')
    p.add_argument('--force', action='store_true',
                   help='overwrite the bag (and its report) of an earlier run')
    p.add_argument('--sim-time', action='store_true', help='lockstep simulation time')
    p.add_argument('--domain-id', type=DOMAIN_ID, default=os.environ.get('ROS_DOMAIN_ID', '0'),
                   help='the ROS 2 domain of the graph (default: ROS_DOMAIN_ID, else 0)')
    p.add_argument('--discovery-range', default='localhost',
                   choices=['localhost', 'subnet', 'system_default'],
                   help='DDS discovery (default: this host only)')
    p.add_argument('--remote', metavar='NODE[,NODE...]',
                   help='nodes that run on another host (started there with `exo-rmrctc '
                   'params` output); this host runs the rest (docs/graph.md)')
    p.add_argument('--separate', action='store_true',
                   help='each node its own process (default: all in one container process)')
    p.add_argument('--respawn', metavar='NODE[,NODE...]',
                   help="restart these nodes when they crash, as ros2 launch's respawn "
                   'does (real time, --separate, not the recorder); a crash of any node '
                   'leaves the others running and marks the run failed (exit 1)')
    p.add_argument('--live', nargs='?', const=DEFAULT_PORT, type=PORT, metavar='PORT',
                   help=f'serve the running graph to Foxglove on ws://127.0.0.1:PORT (default '
                   f'{DEFAULT_PORT}; docs/viewing.md)')
    p.add_argument('--out', help='report folder (default: beside the bag)')
    p.add_argument('--no-figures', action='store_true', help='write no figures')
    add_controller_arg(p)
    add_condition_args(p, graph=True)
    p.set_defaults(func=cmd_run)
    p = add_command(
        sub, 'params', "write the graph's parameter file, as `run` would use it (for nodes "
        'started by hand or on another host)',
        ['exo-rmrctc params --scenario sequential -o params.yaml',
         'exo-rmrctc params --sim-time --config config/my_experiment.yaml -o params.yaml'],
        description='The ROS 2 parameter YAML of every node, as `run` would give them with the '
        'same flags: for `container ... --ros-args --params-file FILE`, `ros2 run exo_rmrctc '
        '<node> --ros-args --params-file FILE`, or the nodes of another host (README, The node '
        'graph).')
    p.add_argument('--scenario', default='sequential',
                   choices=['sequential', 'simultaneous', 'csv'],
                   help="the protocol: the paper's sequential or simultaneous trajectory, or a "
                        'CSV (its csv_path parameter, in a --config file)')
    p.add_argument('--duration', type=DURATION, help='s (default: the trajectory)')
    p.add_argument('--sim-time', action='store_true', help='lockstep simulation time')
    p.add_argument('-o', '--output', help='file to write (default: standard output)')
    add_controller_arg(p)
    add_condition_args(p, graph=True)
    p.set_defaults(func=cmd_params)

"""`simulate`, `robustness`, `compare` and `results`: the offline runs and studies."""
import time

from exo_rmrctc.cli.args import add_command
from exo_rmrctc.cli.args import DURATION
from exo_rmrctc.cli.args import input_file
from exo_rmrctc.cli.args import number
from exo_rmrctc.cli.args import PROCESSES
from exo_rmrctc.cli.common import add_controller_arg
from exo_rmrctc.cli.common import add_partial_arg
from exo_rmrctc.cli.common import conditions_config
from exo_rmrctc.cli.common import conditions_path
from exo_rmrctc.cli.common import opened_bag
from exo_rmrctc.cli.common import print_joint_table
from exo_rmrctc.cli.condition_flags import add_condition_args
from exo_rmrctc.cli.condition_flags import condition_overrides

# s of wall time: the shortest over which simulate prints its speed
MIN_SPEED_SPAN_S = 0.1


def cmd_simulate(args):
    import pathlib
    import time

    from exo_rmrctc.analysis.metrics import summary
    from exo_rmrctc.analysis.metrics import write_summary
    from exo_rmrctc.analysis.plots import figures
    from exo_rmrctc.config import conditions_line
    from exo_rmrctc.config import load_setup
    from exo_rmrctc.core.run_setup import plant_description
    from exo_rmrctc.core.simulator import simulate
    from exo_rmrctc.io.run_bag import write_run
    shared = {'scenario': args.scenario}
    if args.scenario == 'csv':
        if not args.csv_path:
            raise ValueError('--csv-path must be given with --scenario csv (--csv-path: none)')
        shared['csv_path'] = args.csv_path
    code = opened_bag(args.delay_from, args.partial)[0] if args.delay_from else 0
    config = conditions_config(args, shared)
    setup = load_setup(config)
    print(conditions_line(setup), flush=True)
    start = time.perf_counter()
    result = simulate(setup, duration=args.duration)
    wall = time.perf_counter() - start
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_run(result, out / 'run.mcap', robot_description=plant_description(setup))
    data = summary(result)
    write_summary(data, out / 'summary.json')
    if not args.no_figures:
        figures(result, out)
    speed = (f' ({result.duration / wall:.0f}x real time)' if wall >= MIN_SPEED_SPAN_S else
             f' (no speed figure: the run took under {MIN_SPEED_SPAN_S:g} s)')
    print(f'{result.meta["controller"]} on {args.scenario}, plant {result.meta["plant_engine"]}'
          f': {result.duration:.3g} s simulated '
          f'in {wall:.2f} s{speed}; wrote {out}/')
    print_joint_table(data)
    return code


def cmd_robustness(args):
    import pathlib

    from exo_rmrctc.analysis import monte_carlo
    from exo_rmrctc.analysis import robustness
    from exo_rmrctc.config import conditions_line
    from exo_rmrctc.config import load_setup
    from exo_rmrctc.core.model.kinematics import JOINT_NAMES
    scenarios = robustness.SCENARIOS if args.scenario == 'both' else (args.scenario,)
    path, overrides = conditions_path(args), condition_overrides(args)
    print(conditions_line(load_setup(conditions_config(args))), flush=True)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.samples is not None:
        start = time.perf_counter()
        records = monte_carlo.monte_carlo(
            out / 'monte_carlo.jsonl', args.samples, path, overrides, scenarios,
            args.controller, processes=args.processes, scheduler=args.scheduler,
            seed=args.seed, progress=not args.quiet, duration=args.duration)
        wall = time.perf_counter() - start
        text = monte_carlo.mc_summary(records, JOINT_NAMES)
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
    from exo_rmrctc.analysis.paper_comparison import COMPARED
    from exo_rmrctc.analysis.paper_comparison import comparison
    from exo_rmrctc.analysis.paper_comparison import markdown
    from exo_rmrctc.config import conditions_line
    from exo_rmrctc.config import load_setup
    from exo_rmrctc.core.model.kinematics import JOINT_NAMES
    print(conditions_line(load_setup(conditions_config(args)), COMPARED), flush=True)
    print(markdown(comparison(conditions_path(args), condition_overrides(args)),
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


def add_parsers(sub):
    p = add_command(
        sub, 'simulate', 'offline run: bag, summary.json and figures',
        ['exo-rmrctc simulate --scenario sequential --out out/seq',
         'exo-rmrctc simulate --scenario simultaneous --controller rmrctc --out out/eq54',
         'exo-rmrctc simulate --config config/my_experiment.yaml --out out/mine',
         'exo-rmrctc simulate --plant-weight-lb 150 --plant-height-in 60 --payload-kg 3 '
         '--out out/light'],
        description='One run of the protocol on the simulated leg, deterministic and faster '
        'than real time, under the realistic set unless --conditions ideal (its first line '
        'says what runs). It writes OUT/run.mcap (a bag as the graph records it), '
        'summary.json (errors and torque quality per joint), and the figures tracking.png, '
        "error.png, torque.png and friction.png; the errors are measured on the plant's "
        'true state.')
    p.add_argument('--scenario', default='sequential',
                   choices=['sequential', 'simultaneous', 'csv'],
                   help="the protocol: the paper's sequential (one joint after another) or "
                        'simultaneous (all joints at once) trajectory, or a CSV of your own')
    p.add_argument('--csv-path', type=input_file('--csv-path'),
                   help='trajectory CSV for --scenario csv (time, 7 positions)')
    add_controller_arg(p)
    p.add_argument('--duration', type=DURATION, help='s (default: the whole trajectory)')
    p.add_argument('--out', default='out/simulate', help='output folder')
    p.add_argument('--no-figures', action='store_true', help='write no figures')
    add_partial_arg(p)
    add_condition_args(p)
    p.set_defaults(func=cmd_simulate)
    p = add_command(
        sub, 'robustness', 'Section 6: one factor at a time (Table 7), or a Monte Carlo over '
        'all of them',
        ['exo-rmrctc robustness --out out/table7',
         'exo-rmrctc robustness --scenario sequential --controller rmrctc --out out/t7_eq54',
         'exo-rmrctc robustness --samples 30 --out out/mc'],
        description="The paper's Section 6 on both scenarios: sweeps of the simulated person's "
        'weight and height, the payload, the friction and the delay, one at a time, each run '
        "against the paper's errors; table7.md, table7.csv and histograms_<scenario>.png in "
        'OUT. With --samples: a Monte Carlo over all of them at once, written as it goes to '
        'OUT/monte_carlo.jsonl and resumed by the same command.')
    p.add_argument('--scenario', default='both', choices=['both', 'sequential', 'simultaneous'],
                   help='the scenarios to run')
    add_controller_arg(p)
    p.add_argument('--processes', type=PROCESSES, default=2, help='local worker processes')
    p.add_argument('--samples', type=number('--samples', int, 1, 10 ** 7),
                   help='Monte Carlo: this many samples of subject, payload, friction and delay '
                        'at once; written as they come to OUT/monte_carlo.jsonl, and a run '
                        'given the same OUT resumes')
    p.add_argument('--seed', type=number('--seed', int, 0, 2 ** 63 - 1), default=0,
                   help='Monte Carlo seed')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='Monte Carlo on a dask.distributed cluster (tcp://host:8786) instead '
                        'of local processes')
    p.add_argument('--duration', type=DURATION, help='Monte Carlo: s of each scenario (default: '
                   'all of it)')
    p.add_argument('--out', default='out/robustness', help='output folder')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    add_condition_args(p)
    p.set_defaults(func=cmd_robustness)
    p = add_command(
        sub, 'compare', 'Section 5 side by side with the paper (all controllers)',
        ['exo-rmrctc compare', 'exo-rmrctc compare --conditions ideal',
         'exo-rmrctc compare --delay-periods 2'],
        description="Both scenarios with the paper's three controllers (RMRCTC, MRCTC, CTC) and "
        "rmrctc-observer, each joint's largest error beside the paper's, the controller's "
        'computation time, and the torque quality (docs/results.md).')
    add_condition_args(p)
    p.set_defaults(func=cmd_compare)
    p = add_command(
        sub, 'results', 'every figure docs/results.md quotes, computed afresh',
        ['exo-rmrctc results', 'exo-rmrctc results --check docs/results.md',
         'exo-rmrctc results --update docs/results.md'],
        description='Runs every study docs/results.md quotes (a few minutes on two '
        'processes) and prints its generated blocks; --check exits 1 where the file differs '
        'from them, --update rewrites them in the file.')
    group = p.add_mutually_exclusive_group()
    group.add_argument('--update', metavar='FILE', help="rewrite FILE's generated blocks")
    group.add_argument('--check', metavar='FILE', type=input_file('--check'),
                       help='exit 1 if a generated block of FILE is not what the code gives')
    p.add_argument('--processes', type=PROCESSES, default=2, help='local worker processes')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=cmd_results)

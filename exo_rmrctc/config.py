"""The packaged parameter files, and which of them each command starts from.

config/ holds ROS 2 parameter YAML (core/params.py validates it). Which files a command layers
is a policy of its own, decided here once for every command, offline (simulate, compare,
robustness, gains) and the node graph (run, params) alike, so that `run --sim-time` and
`simulate` of the same flags run the same world:
- a condition set: realistic (config/realistic.yaml, the default) or ideal (the built-in
  defaults), with any --config files on top, a later file winning;
- a real-time graph on the ideal set also layers config/realtime.yaml, whose Eq 54 gains
  tolerate the command delays of a real-time run on a shared host (docs/gains.md); the
  realistic set's controller is designed for them already.
"""
import pathlib

__all__ = ['CONDITIONS', 'packaged', 'offline_files', 'graph_files', 'load_setup',
           'idle_gain_warnings', 'conditions_line', 'velocity_filter_text']

CONDITIONS = ('realistic', 'ideal')


def packaged(name):
    """The path of config/<name>: beside the package in a source tree, else in the ament share
    folder of an installed package."""
    here = pathlib.Path(__file__).resolve().parent.parent / 'config' / name
    if here.is_file():
        return str(here)
    from ament_index_python.packages import get_package_share_directory
    return str(pathlib.Path(get_package_share_directory('exo_rmrctc')) / 'config' / name)


def offline_files(conditions=None, configs=()):
    """The parameter files an offline tool layers, in order, or None for the built-in
    defaults. conditions : 'realistic', 'ideal' or None (realistic); configs : --config
    files, layered on top of the condition set: a file that sets two gains changes those two
    gains of the set, it does not take the set's place."""
    files = list(configs or ())
    if conditions is None:
        conditions = 'realistic'
    if conditions == 'realistic':
        files.insert(0, packaged('realistic.yaml'))
    return files or None


def graph_files(conditions=None, configs=(), lockstep=False):
    """The parameter files the node graph layers, in order, or None for the built-in
    defaults: offline_files, and in real time on the ideal set config/realtime.yaml first."""
    files = offline_files(conditions, configs)
    if not lockstep and conditions == 'ideal':
        files = [packaged('realtime.yaml')] + (files or [])
    return files


def idle_gain_warnings(config):
    """One warning line per user's parameter file of config that sets joint_controller gains
    the controller that runs does not read (another law's: core.control.laws.idle_gains) and
    none of its own, naming the gains, the laws that read them and the controller that runs.
    A file with the running law's gains too (a parameter dump carries every law's, so that
    any law runs by name) is tuned for it, and the packaged files are left out for the same
    reason."""
    from exo_rmrctc.core.control.laws import by_name
    from exo_rmrctc.core.control.laws import idle_gains
    controller = config['/**']['controller']
    ours = pathlib.Path(packaged('default.yaml')).resolve().parent
    lines = []
    for source, sections in config.layers:
        if pathlib.Path(source).resolve().parent == ours:
            continue
        names = sections.get('joint_controller', ())
        idle = idle_gains(controller, names)
        if idle and not set(names) & set(by_name(controller).gains):
            owners = sorted({law for laws in idle.values() for law in laws})
            lines.append(f'warning: {source} sets {", ".join(idle)}, the gains of '
                         f'{", ".join(owners)}, but the controller that runs is {controller}: '
                         f'they do not act (--controller chooses the law)')
    return lines


def velocity_filter_text(cutoffs_hz):
    """The velocity filter's cutoffs as text: one figure when every joint has it."""
    unique = sorted(set(float(f) for f in cutoffs_hz))
    if len(unique) == 1:
        return f'{unique[0]:g} Hz'
    return ', '.join(f'{float(f):g}' for f in cutoffs_hz) + ' Hz (per joint)'


def conditions_line(setup, controllers=None):
    """What a run runs, in one line: its parameter files, the controller (or the controllers
    a study runs, by name), the controller's model and the plant (subjects, payloads,
    physics), the command delay and the sensors."""
    config, plant = setup.config, setup.config['plant_simulator']
    bits, cutoffs = plant['encoder_bits'], config['/**']['velocity_filter_hz']
    sensors = (f'{bits}-bit encoders' if bits else 'exact positions') + ', ' + (
        f'velocity filtered at {velocity_filter_text(cutoffs)}' if max(cutoffs) > 0
        else 'exact velocities')
    delay = (f'delays from {config["simulator"]["delay_from"]}'
             if config['simulator']['delay_from'] else
             f'delay {plant["delay_periods"]} period(s)')
    source = 'the built-in defaults' if config.source == '<defaults>' else config.source
    ran = (f'controllers {", ".join(controllers)}' if controllers else
           f'controller {config["/**"]["controller"]}')
    return (f'conditions: {source}; {ran}; model '
            f'{setup.model.subject.label}; plant {setup.plant_model.subject.label} '
            f'({plant["engine"]}); {delay}; {sensors}')


def load_setup(config):
    """core.run_setup.build_setup of a configuration, with the command delays of the real-time
    bag its simulator.delay_from names read from that bag (core reads no bags)."""
    from exo_rmrctc.core.run_setup import build_setup
    path = config['simulator']['delay_from']
    if not path:
        return build_setup(config)
    from exo_rmrctc.io.run_bag import command_delays
    return build_setup(config, command_delays(path, config['/**']['base_period_s']))

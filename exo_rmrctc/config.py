"""The packaged parameter files, and which of them each command starts from.

config/ holds ROS 2 parameter YAML (core/params.py validates it). Which files a command layers
is a policy of its own, decided here once for every command, offline (simulate, compare,
robustness, gains) and the node graph (run, params) alike, so that `run --sim-time` and
`simulate` of the same flags run the same world:
- a condition set: realistic (config/realistic.yaml, the default) or ideal (the built-in
  defaults), with any --config files on top, a later file winning; --config alone replaces
  the condition set;
- a real-time graph on the ideal set also layers config/realtime.yaml, whose Eq 54 gains
  tolerate the command delays of a real-time run on a shared host (docs/gains.md); the
  realistic set's controller is designed for them already.
"""
import pathlib

__all__ = ['CONDITIONS', 'packaged', 'offline_files', 'graph_files', 'load_setup']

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
    defaults. conditions : 'realistic', 'ideal' or None (realistic, unless configs are given);
    configs : --config files, layered on top of the condition set."""
    files = list(configs or ())
    if conditions is None and not files:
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


def load_setup(config):
    """core.run_setup.build_setup of a configuration, with the command delays of the real-time
    bag its simulator.delay_from names read from that bag (core reads no bags)."""
    from exo_rmrctc.core.run_setup import build_setup
    path = config['simulator']['delay_from']
    if not path:
        return build_setup(config)
    from exo_rmrctc.io.run_bag import command_delays
    return build_setup(config, command_delays(path, config['/**']['base_period_s']))

"""The packaged parameter files, and which of them each command starts from.

config/ holds ROS 2 parameter YAML (core/params.py validates it). Which files a command layers
is a policy of its own, decided here once for every command:
- the offline tools (simulate, compare, robustness, gains) start from a condition set:
  realistic (config/realistic.yaml, the default) or ideal (the built-in defaults), with any
  --config files on top, a later file winning; --config alone replaces the condition set;
- the node graph (run, params) starts from its --config file, else the built-in defaults in
  lockstep and config/realtime.yaml in real time, whose gains tolerate the command delays of
  a real-time run on a shared host (docs/gains.md).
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


def graph_files(config=None, lockstep=False):
    """The parameter file the node graph starts from, or None for the built-in defaults."""
    if config is not None:
        return config
    return None if lockstep else packaged('realtime.yaml')


def load_setup(config):
    """core.setup.build_setup of a configuration, with the state-to-command latencies of the
    real-time bag its simulator.delay_from names read from that bag (core reads no bags)."""
    from exo_rmrctc.core.setup import build_setup
    path = config['simulator']['delay_from']
    if not path:
        return build_setup(config)
    from exo_rmrctc.io.run_bag import state_to_command_latencies
    return build_setup(config, state_to_command_latencies(path))

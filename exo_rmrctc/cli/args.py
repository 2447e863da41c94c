"""The command line's edge: every argument is checked where it is parsed, and a bad one ends
the command with one line, `error: <what> must ... (<what>: <value>)`, and exit 2.

`Parser` is the ArgumentParser of every subcommand: its errors are that one line, without the
usage text. The argument types below check numbers against bounds (those of the parameter
tables where an argument sets a parameter, core/params.py) and files for what the command
reads from them, so that no traceback and no figure of a bad input escapes.
"""
import argparse
import math
import pathlib
import re
import sys

from exo_rmrctc.io.mcap_ros2 import MAGIC

__all__ = ['Parser', 'HelpFormatter', 'add_command', 'number', 'param_spec', 'param_number',
           'plugin_name', 'input_file', 'mcap_file', 'PORT', 'new_file', 'DURATION',
           'PROCESSES', 'DOMAIN_ID', 'GAINS_MAX_DELAY', 'DURATION_MAX_S']

# s: the longest run a command takes (the graph's duration_s allows as much)
DURATION_MAX_S = 1e6


_OURS = re.compile(r'^argument [^:]+: (?=\S+ must )')


class HelpFormatter(argparse.HelpFormatter):
    """Descriptions wrapped, examples as written (indented lines are commands to type), and
    each option's default after its help, where it has one and the help does not say it."""

    def _fill_text(self, text, width, indent):
        blocks = []
        for block in text.split('\n\n'):
            lines = block.splitlines()
            if all(line.startswith('  ') for line in lines[1:]) and len(lines) > 1:
                blocks.append('\n'.join(indent + line for line in lines))
            else:
                blocks.append(super()._fill_text(block, width, indent))
        return '\n\n'.join(blocks)

    def _get_help_string(self, action):
        text = action.help or ''
        if ('default' in text or not action.option_strings
                or any(action.default is none for none in (None, False, argparse.SUPPRESS))):
            return text
        return f'{text} (default: %(default)s)'


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one `error:` line and exit 2, and whose help shows
    the defaults (HelpFormatter)."""

    def __init__(self, *args, formatter_class=HelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)

    def error(self, message):
        # argparse prefixes its type errors with 'argument --x: '; ours name the argument
        # themselves
        print(f'error: {_OURS.sub("", message)}', file=sys.stderr)
        sys.exit(2)


def add_command(sub, name, summary, examples, description=''):
    """A subcommand's parser: summary (one line, in the command list), description (what it
    does, its outputs; the summary when empty) and examples (command lines, each a string,
    shown under `examples:` at the end of its --help)."""
    lines = '\n'.join(f'  {example}' for example in examples)
    return sub.add_parser(name, help=summary, description=description or summary,
                          epilog=f'examples:\n{lines}')


def number(name, kind=float, lo=-math.inf, hi=math.inf, lo_open=False, unit=''):
    """An argparse type: a finite number of `kind` in [lo, hi] ((lo, hi] with lo_open)."""
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'{name} must be {"an integer" if kind is int else "a number"} '
                f'({name}: {text})') from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f'{name} must be finite ({name}: {text})')
        if value < lo or value > hi or (lo_open and value == lo):
            low = f'> {lo:g}' if lo_open else f'>= {lo:g}'
            within = low if hi == math.inf else (f'in ({lo:g}, {hi:g}]' if lo_open
                                                 else f'in [{lo:g}, {hi:g}]')
            raise argparse.ArgumentTypeError(
                f'{name} must be {within}{" " + unit if unit else ""} ({name}: {text})')
        return value
    return parse


_PLUGIN = re.compile(r'^[A-Za-z_]\w*((/|::)[A-Za-z_]\w*)+$')


def plugin_name(name):
    """An argparse type: a pluginlib class name, `package/Class` (or `ns::Class`), as a
    <ros2_control> block's <plugin> takes it."""
    def parse(text):
        if not _PLUGIN.match(text):
            raise argparse.ArgumentTypeError(
                f'{name} must be a plugin class name such as mock_components/GenericSystem '
                f'({name}: {text!r})')
        return text
    return parse


def param_spec(section, param):
    """The row of a parameter in the tables (core/params.py)."""
    from exo_rmrctc.core.params import TABLES
    return next(p for p in TABLES[section] if p.name == param)


def param_number(name, section, param):
    """number() with the bounds of a parameter of the tables (core/params.py), which the
    argument sets: the command line and the parameter file refuse the same values."""
    spec = param_spec(section, param)
    return number(name, int if spec.kind == 'int' else float, spec.lo, spec.hi, unit=spec.unit)


def _readable(name, text, suffix_hint=''):
    path = pathlib.Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f'{name} must be an existing file{suffix_hint} '
                                         f'({name}: {text}: no such file)')
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{name} must be a file{suffix_hint}, not a folder '
                                         f'({name}: {text})')
    try:
        with open(path, 'rb') as f:
            head = f.read(len(MAGIC))
    except OSError as exc:
        raise argparse.ArgumentTypeError(f'{name} must be readable ({name}: {text}: '
                                         f'{exc.strerror})') from None
    return path, head


def input_file(name):
    """An argparse type: an existing, readable file (its contents are the reader's to check)."""
    def parse(text):
        _readable(name, text)
        return text
    return parse


def mcap_file(name):
    """An argparse type: an existing, readable MCAP file (a truncated one is fine: the readers
    take it up to the damage)."""
    def parse(text):
        _path, head = _readable(name, text, ' (an MCAP bag)')
        if head != MAGIC:
            raise argparse.ArgumentTypeError(f'{name} must be an MCAP bag ({name}: {text}: '
                                             'it does not start as one)')
        return text
    return parse


def new_file(name):
    """An argparse type: a file to write, whose folder exists and that is not a folder."""
    def parse(text):
        path = pathlib.Path(text)
        if path.is_dir():
            raise argparse.ArgumentTypeError(f'{name} must be a file, not a folder '
                                             f'({name}: {text})')
        if not path.resolve().parent.is_dir():
            raise argparse.ArgumentTypeError(f'{name} must be in an existing folder '
                                             f'({name}: {text})')
        return text
    return parse


DURATION = number('--duration', float, 0.0, DURATION_MAX_S, lo_open=True, unit='s')
PROCESSES = number('--processes', int, 1, 256)
# ROS 2's domain ids: 0-232 with the default port mapping (0-101 on Linux without clashing
# with the ephemeral ports; the rmw says so at start-up)
DOMAIN_ID = number('--domain-id', int, 0, 232)
# a TCP port (0: any free one)
PORT = number('PORT', int, 0, 65535)
# periods: the coupled analysis grows by a block of states per period of delay (docs/gains.md);
# four times the real-time design's 4 is as far as it says anything useful
GAINS_MAX_DELAY = 16

"""The row type of the parameter tables: one parameter, its kind, default, bounds and units.

core/param_tables.py holds the tables and core/params.py validates against them (read_yaml,
here, reads the files: the parameter files and the urdf command's ros2_control file); the
controller registry (core/control/laws.py) declares in each controller's row the parameters
only that controller reads, so that a new controller is its law and its row.
"""
from dataclasses import dataclass
import math

import yaml

__all__ = ['Param', 'f7', 'read_yaml']


@dataclass(frozen=True)
class Param:
    """One parameter. kind: 'float', 'int', 'bool', 'str', 'float[]', 'str[]'."""

    name: str
    kind: str
    default: object
    description: str
    lo: float = -math.inf
    hi: float = math.inf
    length: int = 0                  # arrays: required length (0 = any, including empty)
    allow_empty: bool = False        # arrays: [] allowed besides `length`
    choices: tuple = ()
    read_only: bool = False
    unit: str = ''


def f7(name, default, description, lo=-math.inf, hi=math.inf, unit='', allow_empty=False):
    """A parameter of 7 floats, one per joint."""
    return Param(name, 'float[]', list(default), description, lo=lo, hi=hi, length=7, unit=unit,
                 allow_empty=allow_empty)


def read_yaml(path):
    """The YAML document of a parameter file; ValueError naming the path and the reason (a
    file that cannot be read, or a syntax error with its line and column)."""
    try:
        with open(path) as f:
            return yaml.safe_load(f) or {}
    except OSError as exc:
        raise ValueError(f'{path}: cannot be read ({exc.strerror})') from None
    except UnicodeDecodeError:
        raise ValueError(f'{path}: not a text file') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f'line {mark.line + 1}, column {mark.column + 1}: ' if mark else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ValueError(f'{path}: not valid YAML ({where}{problem})') from None

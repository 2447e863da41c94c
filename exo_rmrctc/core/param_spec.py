"""The row type of the parameter tables: one parameter, its kind, default, bounds and units.

core/param_tables.py holds the tables and core/params.py validates against them; the
controller registry (core/control/laws.py) declares in each controller's row the parameters
only that controller reads, so that a new controller is its law and its row.
"""
from dataclasses import dataclass
import math

__all__ = ['Param', 'f7']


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

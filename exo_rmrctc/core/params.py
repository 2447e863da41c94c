"""The parameters of every node and of the offline tools: the tables (their rows are
core/param_tables.py; callers read them from here) and their loader.

ROS nodes declare their parameters from the tables; ``load_config`` reads the same ROS 2
parameter YAML (``/**`` for what all nodes share, then one section per node) and validates
it with the same constraints, so a bad value fails the same way offline and in the graph,
naming the parameter and the value.
"""
from dataclasses import dataclass
from dataclasses import field
import math
import os

import yaml

from exo_rmrctc.core.param_spec import Param
from exo_rmrctc.core.param_spec import read_yaml
from exo_rmrctc.core.param_tables import DESIGNED
from exo_rmrctc.core.param_tables import NODES
from exo_rmrctc.core.param_tables import PER_RUN
from exo_rmrctc.core.param_tables import SCHEDULE
from exo_rmrctc.core.param_tables import SHARED
from exo_rmrctc.core.param_tables import TABLES

__all__ = ['Param', 'TABLES', 'SHARED', 'NODES', 'load_config', 'Config', 'validate',
           'DESIGNED', 'SCHEDULE']


def validate(param, value):
    """The value converted to the parameter's kind; ValueError naming the parameter if bad."""
    def fail(why):
        raise ValueError(f'parameter {param.name}: {why} ({param.name}: {value!r})')

    if param.kind == 'bool':
        if not isinstance(value, bool):
            fail('must be true or false')
        return value
    if param.kind == 'str':
        if not isinstance(value, str):
            fail('must be a string')
        if param.choices and value not in param.choices:
            fail(f'must be one of {list(param.choices)}')
        return value
    if param.kind in ('float', 'int'):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail('must be a number')
        if param.kind == 'int' and float(value) != int(value):
            fail('must be an integer')
        v = int(value) if param.kind == 'int' else float(value)
        if not math.isfinite(v) or not (param.lo <= v <= param.hi):
            fail(f'must be finite and in [{param.lo:g}, {param.hi:g}]')
        return v
    if param.kind in ('float[]', 'str[]'):
        if not isinstance(value, (list, tuple)):
            fail('must be a list')
        if param.length and len(value) != param.length and not (param.allow_empty
                                                                 and len(value) == 0):
            fail(f'must have {param.length} values, not {len(value)}')
        if param.kind == 'str[]':
            if not all(isinstance(v, str) for v in value):
                fail('must be a list of strings')
            return list(value)
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                fail(f'element {i} must be a number')
            if not math.isfinite(v) or not (param.lo <= v <= param.hi):
                fail(f'element {i} ({v!r}) must be finite and in [{param.lo:g}, {param.hi:g}]')
            out.append(float(v))
        return out
    raise AssertionError(param.kind)


@dataclass
class Config:
    """Resolved parameters: ``config['model_node']['kp']``; every section includes /**."""

    sections: dict = field(default_factory=dict)
    source: str = '<defaults>'
    # (file, {section: the names it sets}) of each parameter file, in the order layered
    layers: tuple = ()

    def __getitem__(self, node):
        return self.sections[node]

    def to_yaml(self):
        """The parameter file of the graph. recorder and player are left out: their
        parameters belong to one run (a node section would outrank `-p path:=...`)."""
        shared = {p.name: self.sections['/**'][p.name] for p in SHARED}
        doc = {'/**': {'ros__parameters': shared}}
        for node, table in NODES.items():
            if node in PER_RUN:
                continue
            doc[node] = {'ros__parameters': {p.name: self.sections[node][p.name]
                                             for p in table}}
        return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=99)


def load_config(path=None, overrides=None):
    """Read ROS 2 parameter YAML (None: defaults) and validate it against the tables.

    path : a file, or a list of files layered in order, a later file's parameters replacing
        an earlier one's (as several --params-file do for a ROS 2 node).
    overrides : {section: {name: value}} applied on top (the CLI's options).
    Unknown sections or parameters are errors: a typo must not silently keep a default.
    """
    paths = [] if path is None else [path] if isinstance(path, (str, os.PathLike)) \
        else list(path)
    source = ' + '.join(str(p) for p in paths) if paths else '<defaults>'
    raw, layers = {}, []
    for one in paths:
        doc = read_yaml(one)
        if not isinstance(doc, dict):
            raise ValueError(f'{one}: not a ROS 2 parameter file (top level is not a map)')
        for section, body in doc.items():
            if section not in TABLES:
                raise ValueError(f'{one}: unknown section {section!r} '
                                 f'(known: {sorted(TABLES)})')
            params = (body or {}).get('ros__parameters', {}) if isinstance(body, dict) \
                else None
            if not isinstance(params, dict):
                raise ValueError(f'{one}: section {section!r} needs a ros__parameters map')
            raw.setdefault(section, {}).update(params)
        layers.append((str(one), {section: tuple(((body or {}).get('ros__parameters') or {}))
                                  for section, body in doc.items()}))
    for section, values in (overrides or {}).items():
        raw.setdefault(section, {}).update(values)
    shared = _resolve('/**', SHARED, raw.get('/**', {}), source)
    sections = {'/**': shared}
    for node, table in NODES.items():
        own = _resolve(node, table, raw.get(node, {}), source)
        sections[node] = dict(shared, **own)
    return Config(sections, source, tuple(layers))


def _resolve(section, table, values, source):
    known = {p.name: p for p in table}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f'{source}: unknown parameter {unknown[0]!r} in section {section!r}')
    out = {}
    for name, param in known.items():
        value = values.get(name, param.default)
        try:
            out[name] = validate(param, value)
        except ValueError as exc:
            raise ValueError(f'{source}: [{section}] {exc}') from None
    return out

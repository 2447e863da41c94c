"""A node's parameters from the tables of core/params.py: declared with their descriptors
(ranges, units, read-only), validated as offline, and gains changed at run time."""
import math

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.params import NODES
from exo_rmrctc.core.params import SHARED
from exo_rmrctc.core.params import validate

__all__ = ['declare_parameters', 'config_for', 'gain_callbacks']

_KINDS = {'float': 3, 'int': 2, 'bool': 1, 'str': 4, 'float[]': 8, 'str[]': 9}
_EMPTY = {'float[]': [0.0], 'str[]': ['']}


def declare_parameters(node, section, shared=True):
    """Declare the section's parameters and the shared ones with descriptors (shared: all of
    them, none, or a tuple of their names); return their validated values. Raises ValueError
    naming the parameter when a value is bad."""
    if shared is True or shared is False:
        shared = SHARED if shared else ()
    else:
        shared = tuple(param for param in SHARED if param.name in shared)
    table = shared + NODES[section]
    values = {}
    for param in table:
        desc = ParameterDescriptor(name=param.name, type=_KINDS[param.kind],
                                   description=f'{param.description}'
                                               + (f' [{param.unit}]' if param.unit else ''),
                                   read_only=param.read_only)
        if param.kind == 'float' and math.isfinite(param.lo) and math.isfinite(param.hi):
            desc.floating_point_range = [FloatingPointRange(from_value=float(param.lo),
                                                            to_value=float(param.hi))]
        if param.kind == 'int' and math.isfinite(param.lo) and math.isfinite(param.hi):
            desc.integer_range = [IntegerRange(from_value=int(param.lo), to_value=int(param.hi),
                                               step=1)]
        default = param.default
        if param.kind in _EMPTY and not default:
            desc.dynamic_typing = True      # an empty list has no type of its own
        try:
            declared = node.declare_parameter(param.name, default, desc)
        except Exception as exc:   # rclpy's own range/type checks on declaration
            raise ValueError(f'parameter {param.name}: {exc}') from None
        value = declared.value
        if value is None and param.kind.endswith('[]'):
            value = []       # an empty list default declares as NOT_SET
        if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
            value = list(value)
        if param.kind == 'float[]' and value is not None:
            value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                     for v in value]
        if param.kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[param.name] = validate(param, value)
    return values


def config_for(section, values):
    """A full Config (defaults elsewhere) holding this node's values: for build_setup."""
    shared = {p.name: values[p.name] for p in SHARED}
    own = {p.name: values[p.name] for p in NODES[section]}
    return load_config(overrides={'/**': shared, section: own})


def gain_callbacks(node, section, names, apply):
    """Run-time changes of the named (7,) gain parameters: validated, then applied."""
    params = {p.name: p for p in NODES[section] if p.name in names}

    def on_set(changes):
        for change in changes:
            if change.name in params:
                try:
                    validate(params[change.name], list(change.value))
                except (ValueError, TypeError) as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def post_set(changes):
        updates = {c.name: list(c.value) for c in changes if c.name in params}
        if updates:
            apply(updates)
            node.get_logger().info(f'gains changed: {sorted(updates)}')

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)

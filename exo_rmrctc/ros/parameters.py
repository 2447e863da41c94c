"""A node's parameters from the tables of core/params.py: declared with their descriptors
(ranges, units, read-only), validated as offline, and changed at run time only where they are
applied at once: every other change is refused with its reason."""
import math

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.params import NODES
from exo_rmrctc.core.params import SHARED
from exo_rmrctc.core.params import validate

__all__ = ['declare_parameters', 'config_for', 'writable', 'fix_parameters',
           'run_time_callbacks']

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


def writable(section):
    """The names of the section's parameters (shared ones included) that the table leaves
    writable at run time."""
    return [p.name for p in SHARED + NODES[section] if not p.read_only]


def fix_parameters(node, names, why):
    """Declared parameters that the table leaves writable but this node does not apply at
    run time (the gains of the controllers it does not run), made read-only: rclpy then
    refuses a change of them, and `ros2 param describe` says so, and why."""
    for name in names:
        old = node.describe_parameter(name)      # the node's own: rclpy checks it first
        node.set_descriptor(name, ParameterDescriptor(
            name=name, type=old.type, description=f'{old.description}; read-only: {why}',
            read_only=True, dynamic_typing=old.dynamic_typing,
            floating_point_range=old.floating_point_range,
            integer_range=old.integer_range, additional_constraints=old.additional_constraints))


def run_time_callbacks(node, section, values, refusal, apply):
    """Run-time changes of the section's writable parameters (and the shared ones'), as
    declared: each new value validated against its row (kind, length, every element finite
    and within the row's bounds: rclpy's descriptors check scalar ranges only), then the
    proposed set as a whole by refusal(proposed, changed) -> reason or None, changed being
    {name: validated value}; a refused change leaves every value as it was. After a set,
    apply(changed) applies it at once. values : the node's declared values."""
    rows = {p.name: p for p in SHARED + NODES[section]}
    current = dict(values)

    def validated(changes):
        return {c.name: validate(rows[c.name], _plain(c.value)) for c in changes
                if c.name in rows}

    def on_set(changes):
        try:
            changed = validated(changes)
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        reason = refusal(dict(current, **changed), changed) if changed else None
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def post_set(changes):
        changed = validated(changes)
        if changed:
            current.update(changed)
            apply(changed)
            node.get_logger().info(f'parameters changed: {sorted(changed)}')

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)


def _plain(value):
    """A parameter value as validate takes it: arrays (array.array, numpy) as lists."""
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return list(value)
    return value

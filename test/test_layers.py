"""The package's layers: every import (at any depth, inside functions too) goes down the
layers, no module imports itself back through others, and the core, imported in a fresh
interpreter, loads nothing of the layers above it or of ROS, MCAP or plotting."""
import ast
import json
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'exo_rmrctc'
# what each layer may import of the package, besides itself and exo_rmrctc/__init__.py
ALLOWED = {
    'core': set(),
    'io': {'core'},
    'canopen': {'core'},
    'config': {'core', 'io'},
    'ros': {'core', 'io'},
    'nodes': {'core', 'io', 'ros', 'canopen'},
    'launcher': {'core', 'io', 'ros', 'nodes', 'config'},
    'analysis': {'core', 'io', 'config'},
    'cli': {'core', 'io', 'config', 'ros', 'nodes', 'launcher', 'analysis'},
    'demo': {'cli', 'config'},
}
# the core's rooms, each a sub-package, and what each may import of the others; the core's
# own modules at its top are the base (records, parameter rows, discrete-time helpers) that
# every room may use, or the top (parameters, the run's set-up, the simulator, its result,
# the trajectory), which may use every room and which no room uses
CORE_BASE = {'records', 'param_spec', 'discrete'}
CORE_ALLOWED = {
    'base': set(),
    'model': {'base'},
    'safety': {'base', 'model'},
    'tuning': {'base', 'model'},
    'plants': {'base', 'model'},
    'control': {'base', 'model', 'safety', 'tuning'},
    'loops': {'base', 'model', 'safety', 'plants', 'control'},
    'top': {'base', 'model', 'safety', 'tuning', 'plants', 'control', 'loops'},
}
# what each layer must not import from outside the package
FORBIDDEN = {
    'core': ('rclpy', 'std_msgs', 'sensor_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
             'builtin_interfaces', 'rcl_interfaces', 'std_srvs', 'matplotlib', 'mcap'),
    'io': ('rclpy', 'matplotlib'),
    'canopen': ('rclpy', 'std_msgs', 'sensor_msgs', 'diagnostic_msgs', 'matplotlib'),
    'config': ('rclpy', 'matplotlib'),
    'analysis': ('rclpy',),
}


def _modules():
    """{module name: path} of every module of the package."""
    out = {}
    for path in PACKAGE.rglob('*.py'):
        parts = path.relative_to(ROOT).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        out['.'.join(parts)] = path
    return out


def _imports(name, path, modules):
    """Every module the file imports, at any depth: package modules by name, others by
    their top-level package."""
    found = set()
    package = name if path.name == '__init__.py' else name.rsplit('.', 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                base = '.'.join(package.split('.')[:len(package.split('.')) - node.level + 1]
                                + ([base] if base else []))
            found.add(base)
            found.update(f'{base}.{alias.name}' for alias in node.names
                         if f'{base}.{alias.name}' in modules)
    return {m for m in found if m in modules} | {m.split('.')[0] for m in found
                                                  if not m.startswith('exo_rmrctc')}


def _layer(module):
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else None


def _room(module):
    """The core room of a core module: its sub-package, or base or top for the modules at
    the core's top (None for the core's __init__)."""
    parts = module.split('.')
    if len(parts) < 3:
        return None
    if len(parts) > 3 or (pathlib.Path(PACKAGE, *parts[1:]).is_dir()):
        return parts[2]
    return 'base' if parts[2] in CORE_BASE else 'top'


def test_every_import_goes_down_the_layers():
    modules = _modules()
    wrong = []
    for name, path in modules.items():
        layer = _layer(name)
        if layer is None:
            continue
        for imported in _imports(name, path, modules):
            if imported.startswith('exo_rmrctc'):
                other = _layer(imported)
                if other not in (None, layer) and other not in ALLOWED[layer]:
                    wrong.append(f'{name} imports {imported}')
            elif imported in FORBIDDEN.get(layer, ()):
                wrong.append(f'{name} imports {imported}')
    assert not wrong, '\n'.join(sorted(wrong))


def test_the_cores_rooms_import_down_their_order():
    modules = _modules()
    wrong = []
    for name, path in modules.items():
        room = _room(name) if _layer(name) == 'core' else None
        if room is None:
            continue
        for imported in _imports(name, path, modules):
            other = _room(imported) if _layer(imported) == 'core' else None
            if other not in (None, room) and other not in CORE_ALLOWED[room]:
                wrong.append(f'{name} ({room}) imports {imported} ({other})')
    assert not wrong, '\n'.join(sorted(wrong))


def test_the_cores_rooms_are_the_ones_listed():
    rooms = {p.name for p in (PACKAGE / 'core').iterdir()
             if p.is_dir() and (p / '__init__.py').exists()}
    assert rooms == set(CORE_ALLOWED) - {'base', 'top'}
    assert all((PACKAGE / 'core' / f'{m}.py').exists() for m in CORE_BASE)


def test_no_module_imports_itself_back():
    modules = _modules()
    edges = {name: {m for m in _imports(name, path, modules) if m.startswith('exo_rmrctc')
                    and m != name} for name, path in modules.items()}
    # a package imports its __init__ on the way to any of its modules: not an edge back
    state, cycles = {}, []

    def visit(name, stack):
        state[name] = 'open'
        for other in sorted(edges[name]):
            if name.startswith(other + '.'):
                continue
            if state.get(other) == 'open':
                cycles.append(' -> '.join(stack[stack.index(other):] + [other]))
            elif other not in state:
                visit(other, stack + [other])
        state[name] = 'done'

    for name in sorted(edges):
        if name not in state:
            visit(name, [name])
    assert not cycles, '\n'.join(cycles)


@pytest.mark.parametrize('module', sorted(m for m in _modules() if _layer(m) == 'core'))
def test_core_loads_nothing_above_it_in_a_fresh_interpreter(module):
    code = (f'import sys, json; import {module}; '
            'print(json.dumps(sorted(sys.modules)))')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          cwd=ROOT, check=True)
    loaded = json.loads(done.stdout.splitlines()[-1])
    above = [m for m in loaded if m.split('.')[0] in FORBIDDEN['core']
             or (m.startswith('exo_rmrctc.') and _layer(m) not in ('core', None))]
    assert not above, f'{module} loads {above}'

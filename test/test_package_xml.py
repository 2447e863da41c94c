"""package.xml declares what the package uses, as rosdep installs it on a Jazzy host: every
ROS package the code imports or whose messages the bags carry, and every third-party Python
module, each with the right dependency kind."""
import ast
import pathlib
import re
import sys
import xml.etree.ElementTree as ET

import pytest

from exo_rmrctc.io.mcap_ros2 import message_definition
from exo_rmrctc.io.topics import TOPICS

ROOT = pathlib.Path(__file__).resolve().parents[1]
# third-party Python modules -> their rosdep keys
PYTHON_KEYS = {'numpy': 'python3-numpy', 'numba': 'python3-numba', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'mcap': 'python3-mcap-pip',
               'mujoco': 'python3-mujoco-pip', 'foxglove': 'python3-foxglove-sdk-pip',
               'can': 'python3-can', 'canopen': 'python3-canopen-pip'}
RUNTIME = ('exec_depend', 'depend')
# optional modules, imported only inside the function that needs them: not run-time
# dependencies, so package.xml leaves them out (docs/dependencies.md)
OPTIONAL = {'distributed': 'exo-rmrctc robustness --scheduler (a Dask cluster)'}


def _declared():
    tree = ET.parse(ROOT / 'package.xml')
    kinds = {}
    for element in tree.getroot():
        if element.tag.endswith('depend'):
            kinds.setdefault(element.text.strip(), set()).add(element.tag)
    return kinds


def _imports():
    """Top-level module of every import under exo_rmrctc/, with a file that makes it."""
    found = {}
    for path in sorted((ROOT / 'exo_rmrctc').rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                found.setdefault(name.split('.')[0], str(path.relative_to(ROOT)))
    return found


def _module_level_imports():
    """Top-level modules imported at the top level of a file (run on importing it)."""
    found = set()
    for path in sorted((ROOT / 'exo_rmrctc').rglob('*.py')):
        for node in ast.parse(path.read_text(), str(path)).body:
            if isinstance(node, ast.Import):
                found.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                found.add(node.module.split('.')[0])
    return found


def _is_ros_package(name):
    return (pathlib.Path(sys.prefix) / 'share' / name / 'package.xml').is_file()


def _message_packages():
    """Packages of every contract topic's type and of the types their schemas include."""
    packages = set()
    for topic in TOPICS:
        packages.add(topic.type.split('/')[0])
        packages.update(re.findall(r'^MSG: ([a-z_0-9]+)/', message_definition(topic.type),
                                   flags=re.M))
    return packages


def test_every_import_and_message_package_is_declared_with_its_kind():
    declared = _declared()
    missing = []
    for module, where in sorted(_imports().items()):
        if module == 'exo_rmrctc' or module in sys.stdlib_module_names:
            continue
        if module in OPTIONAL:
            assert module not in _module_level_imports(), (
                f'{module} is optional ({OPTIONAL[module]}) but imported at module level')
            continue
        if _is_ros_package(module):
            key = module
        elif module in PYTHON_KEYS:
            key = PYTHON_KEYS[module]
        else:
            pytest.fail(f'{where} imports {module!r}: neither a ROS package nor in '
                        'PYTHON_KEYS (add its rosdep key)')
        if not declared.get(key, set()) & set(RUNTIME):
            missing.append(f'{key} (imported by {where})')
    for package in sorted(_message_packages()):
        if not declared.get(package, set()) & set(RUNTIME):
            missing.append(f'{package} (messages in the bags)')
    assert not missing, 'package.xml lacks exec_depend for: ' + ', '.join(missing)


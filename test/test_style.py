import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_ruff_clean():
    done = subprocess.run([sys.executable, '-m', 'ruff', 'check', 'exo_rmrctc', 'test', 'bench'],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_core_never_imports_ros_or_plotting():
    banned = re.compile(r'^\s*(import|from)\s+(rclpy|std_msgs|sensor_msgs|diagnostic_msgs|'
                        r'rosgraph_msgs|builtin_interfaces|matplotlib|mcap)\b', re.M)
    for path in (ROOT / 'exo_rmrctc' / 'core').rglob('*.py'):
        found = banned.search(path.read_text())
        assert found is None, f'{path.name}: {found.group(0)}'

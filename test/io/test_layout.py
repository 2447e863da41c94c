"""The shipped Foxglove layout (config/foxglove_layout.json) is the contract's
(io/layout.py), and every message path it plots exists in the contract."""
import json
import pathlib
import re

from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.io import topics
from exo_rmrctc.io.layout import ERROR_TOPIC
from exo_rmrctc.io.layout import foxglove_layout

SHIPPED = pathlib.Path(__file__).resolve().parents[2] / 'config' / 'foxglove_layout.json'


def test_the_shipped_layout_is_the_contracts():
    assert json.loads(SHIPPED.read_text()) == foxglove_layout(), \
        'python -m exo_rmrctc.io.layout > config/foxglove_layout.json'


def _paths(layout):
    for panel in layout['configById'].values():
        for path in panel.get('paths', []):
            yield path['value']


def test_every_plotted_path_is_a_field_of_the_contract():
    names = {t.name for t in topics.TOPICS}
    n = len(JOINT_NAMES)
    for value in _paths(foxglove_layout()):
        topic = value.split('.')[0]
        assert topic in names or topic == ERROR_TOPIC, value
        index = re.search(r'\[(\d+)\]', value)
        if topic in (topics.MODEL_STATE, topics.REFERENCE, topics.FRICTION, topics.COMMANDS):
            t = topics.by_name(topic)
            size = (1 if t.stamp else 0) + sum(f.rows for f in t.fields) * n
            assert index and int(index.group(1)) < size, value
        elif topic == topics.JOINT_STATES or topic == ERROR_TOPIC:
            assert index and int(index.group(1)) < n, value


def test_each_joint_has_reference_against_position_and_every_panel_is_placed():
    layout = foxglove_layout()
    for j in range(len(JOINT_NAMES)):
        values = [p['value'] for p in layout['configById'][f'Plot!joint{j}']['paths']]
        assert f'{topics.JOINT_STATES}.position[{j}].@degrees' in values
    placed = set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9]+)"', json.dumps(layout['layout'])))
    for panel in layout['configById']['Tab!joints']['tabs']:
        placed |= set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9]+)"', json.dumps(panel['layout'])))
    assert placed == set(layout['configById']), set(layout['configById']) ^ placed

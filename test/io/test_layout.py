"""The shipped Foxglove layout (config/foxglove_layout.json) is the contract's
(io/layout.py), reads alike in Foxglove and Lichtblick (panel titles, no `.@degrees`), and
every message path it plots exists: a row of the contract's arrays, or a field of its joints
script, which selects the joints of /joint_states by name."""
import json
import pathlib
import re

from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.io import topics
from exo_rmrctc.io.layout import foxglove_layout
from exo_rmrctc.io.layout import JOINT_FIELDS
from exo_rmrctc.io.layout import JOINTS_TOPIC
from exo_rmrctc.io.layout import TITLE

SHIPPED = pathlib.Path(__file__).resolve().parents[2] / 'config' / 'foxglove_layout.json'


def test_the_shipped_layout_is_the_contracts():
    assert json.loads(SHIPPED.read_text()) == foxglove_layout(), \
        'python -m exo_rmrctc.io.layout > config/foxglove_layout.json'


def _paths(layout):
    for panel in layout['configById'].values():
        for path in panel.get('paths', []):
            yield path['value']


def test_every_plotted_path_is_a_field_of_the_contract_or_of_the_joints_script():
    names = {t.name for t in topics.TOPICS}
    n = len(JOINT_NAMES)
    for value in _paths(foxglove_layout()):
        assert '@' not in value, value                 # no path modifiers: Lichtblick has none
        if value.startswith(f'{JOINTS_TOPIC}.'):
            joint, field = value[len(JOINTS_TOPIC) + 1:].split('.')
            assert joint in JOINT_NAMES and field in JOINT_FIELDS, value
            continue
        topic = value.split('.')[0]
        assert topic in names, value
        # a message path may index only arrays whose order the contract fixes, never
        # /joint_states' (its joints are selected by name)
        assert topic != topics.JOINT_STATES or '[' not in value, value
        index = re.search(r'\[(\d+)\]', value)
        if topic in (topics.MODEL_STATE, topics.REFERENCE, topics.FRICTION, topics.COMMANDS):
            t = topics.by_name(topic)
            size = (1 if t.stamp else 0) + sum(f.rows for f in t.fields) * n
            assert index and int(index.group(1)) < size, value


def test_the_joints_script_declares_its_topics_and_a_named_field_per_joint():
    script = foxglove_layout()['userNodes']['joints']['sourceCode']
    assert f'export const output = "{JOINTS_TOPIC}";' in script
    inputs = json.loads(re.search(r'export const inputs = (\[.*\]);', script).group(1))
    assert inputs == [topics.JOINT_STATES, topics.MODEL_STATE, topics.REFERENCE]
    # the output type both viewers derive the topic's schema from: a field per joint, each
    # with every field the plots use
    joint_type = re.search(r'type Joint = \{\n(.*?)\};', script, re.S).group(1)
    assert re.findall(r'(\w+): number;', joint_type) == list(JOINT_FIELDS)
    output_type = re.search(r'type Output = \{\n(.*?)\};', script, re.S).group(1)
    assert re.findall(r'(\w+): Joint;', output_type) == list(JOINT_NAMES)
    assert 'state.name.indexOf(name)' in script


def test_every_panel_has_a_title_both_viewers_read_and_is_placed():
    layout = foxglove_layout()
    for panel_id, panel in layout['configById'].items():
        assert 'title' not in panel, panel_id
        if not panel_id.startswith('Tab!'):
            assert panel[TITLE] and TITLE == 'foxglovePanelTitle', panel_id
    for j, name in enumerate(JOINT_NAMES):
        values = [p['value'] for p in layout['configById'][f'Plot!joint{j}']['paths']]
        assert values == [f'{JOINTS_TOPIC}.{name}.{field}' for field in
                          ('reference_model_deg', 'trajectory_deg', 'position_deg')]
    placed = set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9]+)"', json.dumps(layout['layout'])))
    for panel in layout['configById']['Tab!joints']['tabs']:
        placed |= set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9]+)"', json.dumps(panel['layout'])))
    assert placed == set(layout['configById']), set(layout['configById']) ^ placed


def test_the_panels_an_offline_run_leaves_empty_say_so():
    config = foxglove_layout()['configById']
    assert 'offline' in config['DiagnosticSummary!nodes'][TITLE]
    assert 'offline' in config['StateTransitions!operator'][TITLE]
    assert 'operator' in config['StateTransitions!operator'][TITLE]

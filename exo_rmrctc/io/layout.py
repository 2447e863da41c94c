"""The Foxglove layout shipped as config/foxglove_layout.json, built from the contract (the
topics, their fields' rows and the joint order), so that it cannot drift from what the graph
publishes; test/io/test_layout.py holds the shipped file to it. Rewrite it with

    python -m exo_rmrctc.io.layout > config/foxglove_layout.json

Panels: the 3D leg (the URDF from /robot_description, posed by /tf), reference against
position for each joint (the reference model's, which the fast loop tracks, and the
trajectory's), the tracking error (the model's position minus the measured one), the
commanded and the applied torque, the plant's friction, the diagnostics and the e-stop and
heartbeat states.

It reads alike in Foxglove and in Lichtblick: each panel's title is `foxglovePanelTitle`, the
key both read (Lichtblick's PANEL_TITLE_CONFIG_KEY, suite-base/src/util/layout.ts), and what
a message path cannot say is a user script's (`userNodes`, the key both keep them under).
/joint_states carries its joints by name, in any order, and a message path can index its
position array but not select by the parallel name array; Lichtblick has no `.@degrees`
modifier. So the script JOINTS_TOPIC gives, at each /joint_states message, every joint by
name with the fields of JOINT_FIELDS in degrees (and N m): the position, the reference
model's and the trajectory's moved to the state's stamp as the joint controller moves them,
the tracking error, the applied torque. The arrays of the contract's own topics (commands,
friction) are in the configured joint order and are plotted by their rows.
"""
import json

from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.urdf import BASE_LINK
from exo_rmrctc.io import topics

__all__ = ['foxglove_layout', 'layout_json', 'JOINTS_TOPIC', 'JOINT_FIELDS', 'TITLE']

JOINTS_TOPIC = '/studio_script/joints'
# each joint's fields in the script's output, and what each is
JOINT_FIELDS = {
    'position_deg': 'the measured position (/joint_states, deg)',
    'reference_model_deg': "the reference model's position at the state's stamp (deg)",
    'trajectory_deg': "the trajectory's position at the state's stamp (deg)",
    'error_deg': 'the tracking error: reference model minus position (deg)',
    'applied_nm': 'the applied torque (/joint_states effort, N m)',
}
TITLE = 'foxglovePanelTitle'
# the script's inputs: the motion samples it moves to each state's stamp
_MOTIONS = {'model': topics.MODEL_STATE, 'reference': topics.REFERENCE}


def _row(topic, field, j):
    """The data[] index of row j of a field of a stamped Float64MultiArray topic."""
    t = topics.by_name(topic)
    index = 1 if t.stamp else 0
    for f in t.fields:
        if f.name == field:
            return index + j
        index += f.rows * len(JOINT_NAMES)
    raise KeyError(field)


def _path(value, label, color=None):
    out = {'value': value, 'enabled': True, 'timestampMethod': 'receiveTime', 'label': label}
    if color:
        out['color'] = color
    return out


def _joint(name, field):
    return f'{JOINTS_TOPIC}.{name}.{field}'


def _plot(title, paths):
    return {TITLE: title, 'paths': paths, 'showLegend': True, 'legendDisplay': 'floating',
            'showXAxisLabels': True, 'showYAxisLabels': True, 'isSynced': True,
            'xAxisVal': 'timestamp', 'followingViewWidth': 10}


def _joints_script():
    inputs = [topics.JOINT_STATES] + list(_MOTIONS.values())
    fields = ''.join(f'  {field}: number;\n' for field in JOINT_FIELDS)
    joints = ''.join(f'  {name}: Joint;\n' for name in JOINT_NAMES)
    blocks = {
        key: '{ ' + ', '.join(f'{block}: {_row(topic, block, 0)}' for block in
                              ('position', 'velocity', 'acceleration')) + ' }'
        for key, topic in _MOTIONS.items()}
    event = ''.join(f'\n  | Input<"{topic}">' for topic in inputs)
    names = ''.join(f'  "{name}",\n' for name in JOINT_NAMES)
    return (
        '// Every joint by name, in degrees (exo_rmrctc/io/layout.py writes this script). At\n'
        "// each /joint_states message: the measured position, the reference model's (what the\n"
        "// fast loop tracks) and the trajectory's, each moved from its newest sample to the\n"
        "// state's stamp under its velocity and acceleration as the joint controller moves\n"
        '// them, the tracking error (model minus measured) and the applied torque (N m). A\n'
        '// joint the state lacks, or a stream not received yet, is NaN.\n'
        'import { Input } from "./types";\n\n'
        f'export const inputs = {json.dumps(inputs)};\n'
        f'export const output = "{JOINTS_TOPIC}";\n\n'
        f'type Joint = {{\n{fields}}};\n'
        f'type Output = {{\n{joints}}};\n'
        'type Blocks = { position: number; velocity: number; acceleration: number };\n'
        'type Sample = { data: ArrayLike<number>; at: Blocks };\n'
        f'type ScriptInput ={event};\n\n'
        f'const JOINTS = [\n{names}];\n'
        "// where each block starts in data[] (data[0] is the sample's stamp, s)\n"
        f'const MODEL: Blocks = {blocks["model"]};\n'
        f'const REFERENCE: Blocks = {blocks["reference"]};\n'
        'const DEG = 180 / Math.PI;\n'
        'let model: Sample | undefined;\n'
        'let reference: Sample | undefined;\n\n'
        "// a ROS 2 time (s): decoded as {sec, nanosec}, which the viewers' types call\n"
        '// {sec, nsec}\n'
        'function seconds(stamp: { sec: number; nsec?: number; nanosec?: number }): number {\n'
        '  return stamp.sec + (stamp.nanosec ?? stamp.nsec ?? 0) * 1e-9;\n'
        '}\n\n'
        '// joint j of a sample moved to t (s) under its held acceleration\n'
        'function at(sample: Sample | undefined, j: number, t: number): number {\n'
        '  if (sample === undefined) return NaN;\n'
        '  const d = sample.data;\n'
        '  const dt = t - d[0];\n'
        '  return d[sample.at.position + j] + d[sample.at.velocity + j] * dt +\n'
        '    0.5 * d[sample.at.acceleration + j] * dt * dt;\n'
        '}\n\n'
        'export default function script(event: ScriptInput): Output | undefined {\n'
        f'  if (event.topic === "{topics.MODEL_STATE}") {{\n'
        '    model = { data: event.message.data, at: MODEL };\n'
        '    return undefined;\n'
        '  }\n'
        f'  if (event.topic === "{topics.REFERENCE}") {{\n'
        '    reference = { data: event.message.data, at: REFERENCE };\n'
        '    return undefined;\n'
        '  }\n'
        '  const state = event.message;\n'
        '  const t = seconds(state.header.stamp);\n'
        '  const out: Record<string, Joint> = {};\n'
        '  JOINTS.forEach((name, j) => {\n'
        '    const k = state.name.indexOf(name);\n'
        '    const q = k < 0 ? NaN : state.position[k];\n'
        '    const m = at(model, j, t);\n'
        '    out[name] = {\n'
        '      position_deg: q * DEG,\n'
        '      reference_model_deg: m * DEG,\n'
        '      trajectory_deg: at(reference, j, t) * DEG,\n'
        '      error_deg: (m - q) * DEG,\n'
        '      applied_nm: k < 0 || k >= state.effort.length ? NaN : state.effort[k],\n'
        '    };\n'
        '  });\n'
        '  return out as Output;\n'
        '}\n')


def foxglove_layout():
    """The layout as a dict (Foxglove's and Lichtblick's layout JSON)."""
    config = {
        '3D!leg': {
            TITLE: '3D: the leg (/robot_description posed by /tf)',
            'followTf': BASE_LINK, 'followMode': 'follow-pose',
            'cameraState': {'distance': 2.2, 'perspective': True, 'phi': 70.0,
                            'thetaOffset': 35.0, 'targetOffset': [0.0, 0.0, -0.4]},
            'layers': {'grid': {'layerId': 'foxglove.Grid', 'visible': True,
                                'frameId': BASE_LINK, 'size': 2, 'divisions': 20},
                       'leg': {'layerId': 'foxglove.Urdf', 'visible': True,
                               'sourceType': 'topic', 'topic': topics.ROBOT_DESCRIPTION,
                               'displayMode': 'auto'}},
            'scene': {'transforms': {'showLabel': False, 'axisScale': 0.5}},
        },
        'Plot!error': _plot('tracking error (deg)', [
            _path(_joint(name, 'error_deg'), name) for name in JOINT_NAMES]),
        'Plot!commanded': _plot('commanded torque (N m)', [
            _path(f'{topics.COMMANDS}.data[{_row(topics.COMMANDS, "effort", j)}]', name)
            for j, name in enumerate(JOINT_NAMES)]),
        'Plot!applied': _plot('applied torque (N m)', [
            _path(_joint(name, 'applied_nm'), name) for name in JOINT_NAMES]),
        'Plot!friction': _plot('plant friction (N m)', [
            _path(f'{topics.FRICTION}.data[{_row(topics.FRICTION, "friction", j)}]', name)
            for j, name in enumerate(JOINT_NAMES)]),
        # an offline run has no nodes and no operator: these two stay empty for it, and the
        # operator's two for a graph run without one; their titles say so
        'DiagnosticSummary!nodes': {
            TITLE: "diagnostics: each node's status (none in an offline run)",
            'minLevel': 0, 'pinnedIds': [], 'hardwareIdFilter': '',
            'topicToRender': topics.DIAGNOSTICS},
        'StateTransitions!operator': {
            TITLE: "e-stop and heartbeat: the operator's (none without one, as offline)",
            'paths': [
                {'value': f'{topics.ESTOP}.data', 'timestampMethod': 'receiveTime',
                 'label': 'e-stop'},
                {'value': f'{topics.HEARTBEAT}.data', 'timestampMethod': 'receiveTime',
                 'label': 'heartbeat'}], 'isSynced': True},
    }
    for j, name in enumerate(JOINT_NAMES):
        config[f'Plot!joint{j}'] = _plot(f'{name} (deg)', [
            _path(_joint(name, 'reference_model_deg'), 'reference model'),
            _path(_joint(name, 'trajectory_deg'), 'trajectory'),
            _path(_joint(name, 'position_deg'), 'position')])
    joints = [f'Plot!joint{j}' for j in range(len(JOINT_NAMES))]
    config['Tab!joints'] = {'activeTabIdx': 0, 'tabs': [
        {'title': 'reference vs position', 'layout': _stack(joints, 'column')},
        {'title': 'torque and friction', 'layout': _stack(
            ['Plot!commanded', 'Plot!applied', 'Plot!friction'], 'column')}]}
    layout = {
        'direction': 'row', 'splitPercentage': 38,
        'first': {'direction': 'column', 'splitPercentage': 55, 'first': '3D!leg',
                  'second': {'direction': 'column', 'splitPercentage': 60,
                             'first': 'DiagnosticSummary!nodes',
                             'second': 'StateTransitions!operator'}},
        'second': {'direction': 'column', 'splitPercentage': 70, 'first': 'Tab!joints',
                   'second': 'Plot!error'},
    }
    return {'configById': config, 'globalVariables': {},
            'userNodes': {'joints': {'name': 'joints', 'sourceCode': _joints_script()}},
            'playbackConfig': {'speed': 1.0}, 'layout': layout}


def _stack(panels, direction):
    """Panels one after another, in equal shares."""
    if len(panels) == 1:
        return panels[0]
    return {'direction': direction, 'splitPercentage': 100.0 / len(panels),
            'first': panels[0], 'second': _stack(panels[1:], direction)}


def layout_json():
    return json.dumps(foxglove_layout(), indent=2) + '\n'


if __name__ == '__main__':
    print(layout_json(), end='')

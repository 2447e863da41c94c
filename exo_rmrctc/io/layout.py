"""The Foxglove layout shipped as config/foxglove_layout.json, built from the contract (the
topics, their fields' rows and the joint order), so that it cannot drift from what the graph
publishes; test/io/test_layout.py holds the shipped file to it. Rewrite it with

    python -m exo_rmrctc.io.layout > config/foxglove_layout.json

Panels: the 3D leg (the URDF from /robot_description, posed by /tf), reference against
position for each joint (the reference model's, which the fast loop tracks, and the
trajectory's), the tracking error (a user script: the model's position at its newest tick
minus the measured one), the commanded and the applied torque, the plant's friction, the
diagnostics and the e-stop and heartbeat states.
"""
import json

from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.urdf import BASE_LINK
from exo_rmrctc.io import topics

__all__ = ['foxglove_layout', 'layout_json', 'ERROR_TOPIC']

ERROR_TOPIC = '/studio_script/tracking_error_deg'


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


def _plot(title, paths):
    return {'title': title, 'paths': paths, 'showLegend': True, 'legendDisplay': 'floating',
            'showXAxisLabels': True, 'showYAxisLabels': True, 'isSynced': True,
            'xAxisVal': 'timestamp', 'followingViewWidth': 10}


def _error_script():
    model = _row(topics.MODEL_STATE, 'position', 0)
    n = len(JOINT_NAMES)
    return (
        "// The tracking error per joint (deg): the reference model's position at its newest\n"
        '// tick minus the measured position (exo_rmrctc/io/layout.py writes this script)\n'
        'import { Input } from "./types";\n\n'
        f'export const inputs = ["{topics.JOINT_STATES}", "{topics.MODEL_STATE}"];\n'
        f'export const output = "{ERROR_TOPIC}";\n\n'
        'type Output = { error_deg: number[] };\n'
        'let model: number[] | undefined;\n\n'
        'export default function script(\n'
        f'  event: Input<"{topics.JOINT_STATES}"> | Input<"{topics.MODEL_STATE}">,\n'
        '): Output | undefined {\n'
        f'  if (event.topic === "{topics.MODEL_STATE}") {{\n'
        f'    model = Array.from(event.message.data).slice({model}, {model + n});\n'
        '    return undefined;\n'
        '  }\n'
        '  if (model === undefined) return undefined;\n'
        '  const q = event.message.position;\n'
        '  return { error_deg: model.map((m, j) => ((m - q[j]) * 180) / Math.PI) };\n'
        '}\n')


def foxglove_layout():
    """The layout as a dict (Foxglove's layout JSON)."""
    config = {
        '3D!leg': {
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
            _path(f'{ERROR_TOPIC}.error_deg[{j}]', name) for j, name in enumerate(JOINT_NAMES)]),
        'Plot!commanded': _plot('commanded torque (N m)', [
            _path(f'{topics.COMMANDS}.data[{_row(topics.COMMANDS, "effort", j)}]', name)
            for j, name in enumerate(JOINT_NAMES)]),
        'Plot!applied': _plot('applied torque (N m)', [
            _path(f'{topics.JOINT_STATES}.effort[{j}]', name)
            for j, name in enumerate(JOINT_NAMES)]),
        'Plot!friction': _plot('plant friction (N m)', [
            _path(f'{topics.FRICTION}.data[{_row(topics.FRICTION, "friction", j)}]', name)
            for j, name in enumerate(JOINT_NAMES)]),
        'DiagnosticSummary!nodes': {'minLevel': 0, 'pinnedIds': [], 'hardwareIdFilter': '',
                                    'topicToRender': topics.DIAGNOSTICS},
        'StateTransitions!operator': {'paths': [
            {'value': f'{topics.ESTOP}.data', 'timestampMethod': 'receiveTime',
             'label': 'e-stop'},
            {'value': f'{topics.HEARTBEAT}.data', 'timestampMethod': 'receiveTime',
             'label': 'heartbeat'}], 'isSynced': True},
    }
    for j, name in enumerate(JOINT_NAMES):
        config[f'Plot!joint{j}'] = _plot(f'{name} (deg)', [
            _path(f'{topics.MODEL_STATE}.data[{_row(topics.MODEL_STATE, "position", j)}]'
                  '.@degrees', 'reference model'),
            _path(f'{topics.REFERENCE}.data[{_row(topics.REFERENCE, "position", j)}].@degrees',
                  'trajectory'),
            _path(f'{topics.JOINT_STATES}.position[{j}].@degrees', 'position')])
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
            'userNodes': {'tracking_error': {'name': 'tracking_error',
                                             'sourceCode': _error_script()}},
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

"""A still of the shipped Foxglove layout (config/foxglove_layout.json) on a bag: what the
live view shows, as one PNG for the README and docs (`exo-rmrctc view BAG --still PNG`).

The same panels, drawn with matplotlib from the bag: the leg posed at one moment by the
URDF's kinematics (the /robot_description the bag carries, as Foxglove's 3D panel poses it
from /tf), the layout's plots (io/layout.py: reference against position for each joint, the
tracking error, commanded and applied torque, the plant's friction) with their titles, series
and labels, and each node's diagnostic level over time. Each plotted path is resolved on the
bag's RunResult (series): a row of the contract's arrays is the RunResult field it fills, and
a field of the layout's joints script is what that script computes from the same messages
(the RunResult's rows are matched by joint name and moved to the states' stamps as the
script moves them; test/processes/test_live_view.py runs the script on a served bag against
them).
"""
import pathlib

import numpy as np

from exo_rmrctc.io import topics
from exo_rmrctc.io.layout import foxglove_layout
from exo_rmrctc.io.layout import JOINTS_TOPIC
from exo_rmrctc.io.layout import TITLE

__all__ = ['still', 'link_origins', 'series', 'SCRIPT_FIELDS']

# the joints script's fields on a RunResult (deg, N m); the applied torque is the RunResult's
# own row, where the script shows the state's effort, the torque of the period before it (one
# base period apart, which a plot at the layout's scale does not show)
SCRIPT_FIELDS = {
    'position_deg': lambda r: np.degrees(r.q),
    'reference_model_deg': lambda r: np.degrees(r.q_model),
    'trajectory_deg': lambda r: np.degrees(r.q_ref),
    'error_deg': lambda r: np.degrees(r.q_model - r.q),
    'applied_nm': lambda r: r.tau_applied,
}

# the layout's Plot panels under the joints' own, left to right
_PANELS = ('Plot!error', 'Plot!commanded', 'Plot!applied', 'Plot!friction')
# the diagnostic levels (core/safety/health.py) as Foxglove's diagnostics panel colours them
_LEVEL_COLORS = {'OK': '#2e7d32', 'WARN': '#f9a825', 'ERROR': '#c62828', 'STALE': '#9e9e9e'}


def link_origins(urdf_text, names, positions):
    """{link: origin (3,) m in the root link's frame} of a URDF at the joint positions
    (rad, in the order of names), and the (parent, child) links of each joint."""
    from exo_rmrctc.io.tf import TransformTree
    tree = TransformTree(urdf_text)
    index = {name: i for i, name in enumerate(names)}
    local = {}
    for j in tree.fixed:
        local[j.child] = (j.parent, np.asarray(j.translation), np.asarray(j.rotation))
    for j in tree.movable:
        translation, rotation = j.transform(float(positions[index[j.name]])
                                            if j.name in index else 0.0)
        local[j.child] = (j.parent, np.asarray(translation), np.asarray(rotation))
    frames = {}

    def frame(link):
        if link in frames:
            return frames[link]
        if link not in local:
            frames[link] = (np.zeros(3), np.eye(3))
            return frames[link]
        parent, translation, rotation = local[link]
        p, r = frame(parent)
        frames[link] = (p + r @ translation, r @ rotation)
        return frames[link]
    for link in local:
        frame(link)
    return {link: f[0] for link, f in frames.items()}, [(p, c) for c, (p, _t, _r) in
                                                          local.items()]


def series(result, path):
    """The values (one per row of result) that a layout's message path plots: a field of the
    joints script (`/studio_script/joints.<joint>.<field>`) or a row of a contract array
    (`<topic>.data[i]`). KeyError for any other."""
    names = list(result.joint_names)
    if path.startswith(f'{JOINTS_TOPIC}.'):
        joint, field = path[len(JOINTS_TOPIC) + 1:].split('.')
        return SCRIPT_FIELDS[field](result)[:, names.index(joint)]
    topic, _, index = path.partition('.data[')
    t = topics.by_name(topic)
    row = int(index.rstrip(']')) - (1 if t.stamp else 0)
    for f in t.fields:
        if 0 <= row < f.rows * len(names) and f.result:
            return getattr(result, f.result)[:, row]
        row -= f.rows * len(names)
    raise KeyError(path)


def still(bag, out_png, at_s=None):
    """Write the still of a bag to out_png; at_s: the moment the leg is drawn at (s from the
    bag's first state; default: the middle of the run). Returns out_png."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from exo_rmrctc.analysis.envelope import Envelope
    from exo_rmrctc.io import cdr
    from exo_rmrctc.io.mcap_ros2 import read_messages
    from exo_rmrctc.io.run_reader import RunWindows
    panels = foxglove_layout()['configById']
    drawn = [k for k in panels if k.startswith('Plot!joint')] + list(_PANELS)
    paths = {p['value'] for k in drawn for p in panels[k]['paths']}
    # the run read window by window: each panel's series is drawn from its Envelope
    windows = RunWindows(bag)
    envelope = None
    for part in windows:
        if envelope is None:
            envelope = Envelope(windows.names, {
                path: lambda r, path=path: series(r, path) for path in paths})
        envelope.add(part)
    result = envelope.drawn(windows.meta)
    urdf = next((cdr.decode_string(data) for _t, _ty, _l, _p, data
                 in read_messages(bag, [topics.ROBOT_DESCRIPTION])), None)
    # the leg is drawn at a row of the run: the first of the Envelope's bucket at `at`
    poses = result.pose_t
    at = poses[len(poses) // 2] if at_s is None else float(at_s)
    k = int(np.clip(np.searchsorted(poses, at), 0, len(poses) - 1))
    names = list(result.joint_names)
    fig = plt.figure(figsize=(16, 9), constrained_layout=True)
    grid = fig.add_gridspec(4, 5)
    _leg_panel(fig.add_subplot(grid[0:2, 0:2], projection='3d'), urdf, names,
               result.pose_q[k], poses[k])
    joints = grid[0:2, 2:5].subgridspec(2, 4)
    for j in range(len(names)):
        ax = fig.add_subplot(joints[j // 4, j % 4])
        _plot_panel(ax, panels[f'Plot!joint{j}'], result, legend=j == 0, fontsize=9)
        ax.axvline(poses[k], color='k', lw=0.5)
    for panel, where in zip(_PANELS, (grid[2, 0:2], grid[2, 2], grid[2, 3], grid[2, 4])):
        _plot_panel(fig.add_subplot(where), panels[panel], result,
                    legend=panel == 'Plot!error', fontsize=10)
    _diagnostics_panel(fig.add_subplot(grid[3, 0:5]), bag, result,
                       panels['DiagnosticSummary!nodes'][TITLE])
    fig.suptitle(f'exo_rmrctc: the layout of config/foxglove_layout.json on '
                 f'{pathlib.Path(bag).name}')
    fig.savefig(out_png, dpi=80)
    plt.close(fig)
    return out_png


def _leg_panel(leg, urdf, names, q, t_k):
    """The 3D panel: the leg at q (rad) posed by the URDF's kinematics, if the bag has one."""
    if urdf is not None:
        origins, segments = link_origins(urdf, names, q)
        for parent, child in segments:
            if parent in origins and child in origins:
                a, b = origins[parent], origins[child]
                leg.plot(*zip(a, b), color='#1565c0', lw=3)
        points = np.array(list(origins.values()))
        leg.scatter(points[:, 0], points[:, 1], points[:, 2], color='#0d47a1', s=12)
        span = max(0.5, np.ptp(points, axis=0).max())
        centre = points.mean(axis=0)
        for axis, c in zip((leg.set_xlim, leg.set_ylim, leg.set_zlim), centre):
            axis(c - span / 2, c + span / 2)
    leg.set_title(f'3D: the leg at t = {t_k:.2f} s (/robot_description posed by /tf)')


def _plot_panel(ax, panel, result, legend, fontsize):
    """A Plot panel of the layout: each of its paths (a series of the DrawnRun result)
    against the run's time, with its label, under the panel's title."""
    for path in panel['paths']:
        ax.plot(result.t, result.derived[path['value']][:, 0], lw=0.8, label=path['label'])
    ax.set_title(panel[TITLE], fontsize=fontsize)
    ax.tick_params(labelsize=7)
    if legend:
        ax.legend(fontsize=6, ncol=2)


def _diagnostics_panel(ax, bag, result, title):
    """Each node's diagnostic level over the run, as Foxglove's diagnostics panel colours
    it, under the layout panel's title."""
    from exo_rmrctc.analysis.report import statuses
    from exo_rmrctc.io.mcap_ros2 import read_messages
    t = result.t
    found = statuses(bag)
    nodes = sorted({name for _t, name, _l, _m in found})
    # the statuses' times are log times: from the first state's (an offline bag's log
    # times are the wall clock's, its stamps the simulation's)
    t0 = next((log_ns for _t, _ty, log_ns, _p, _d in read_messages(bag, [topics.JOINT_STATES])),
              0)
    for row, node in enumerate(nodes):
        # each status holds until the node's next one (in lockstep, sim time runs faster
        # than the 1 Hz of wall time the reports come at)
        own = [((log_ns - t0) * 1e-9, level) for log_ns, name, level, _m in found
               if name == node]
        for (at_s, level), (until, _next) in zip(own, own[1:] + [(t[-1], None)]):
            ax.barh(row, max(until - at_s, 0.02), left=at_s, height=0.6,
                    color=_LEVEL_COLORS.get(level, 'k'))
    if not nodes:
        ax.text(0.5, 0.5, 'no /diagnostics in this bag', ha='center', va='center',
                transform=ax.transAxes)
    ax.set_yticks(range(len(nodes)), nodes, fontsize=8)
    ax.set_xlim(t[0], t[-1])
    ax.set_title(f'{title}; levels: ' + ', '.join(
        f'{name} {color}' for name, color in (('OK', 'green'), ('WARN', 'amber'),
                                               ('ERROR', 'red'), ('STALE', 'grey'))),
        fontsize=10)

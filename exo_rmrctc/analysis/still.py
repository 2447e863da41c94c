"""A still of the shipped Foxglove layout (config/foxglove_layout.json) on a bag: what the
live view shows, as one PNG for the README and docs (`exo-rmrctc view BAG --still PNG`).

The same panels, drawn with matplotlib from the bag: the leg posed at one moment by the
URDF's kinematics (the /robot_description the bag carries, as Foxglove's 3D panel poses it
from /tf), reference against position for each joint, the tracking error, commanded and
applied torque, the plant's friction, and each node's diagnostic level over time.
"""
import pathlib

import numpy as np

__all__ = ['still', 'link_origins']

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


def still(bag, out_png, at_s=None):
    """Write the still of a bag to out_png; at_s: the moment the leg is drawn at (s from the
    bag's first state; default: the middle of the run). Returns out_png."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from exo_rmrctc.io import cdr
    from exo_rmrctc.io.mcap_ros2 import read_messages
    from exo_rmrctc.io.run_bag import read_run
    from exo_rmrctc.io.topics import ROBOT_DESCRIPTION
    result = read_run(bag)
    urdf = next((cdr.decode_string(data) for _t, _ty, _l, _p, data
                 in read_messages(bag, [ROBOT_DESCRIPTION])), None)
    t = result.t
    at = t[len(t) // 2] if at_s is None else float(at_s)
    k = int(np.clip(np.searchsorted(t, at), 0, len(t) - 1))
    names = list(result.joint_names)
    fig = plt.figure(figsize=(16, 9), constrained_layout=True)
    grid = fig.add_gridspec(4, 5)
    _leg_panel(fig.add_subplot(grid[0:2, 0:2], projection='3d'), urdf, names, result.q[k],
               t[k])
    _joint_panels(fig, grid[0:2, 2:5], result, names, t[k])
    _signal_panels(fig, grid, result, names)
    _diagnostics_panel(fig.add_subplot(grid[3, 0:5]), bag, result)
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


def _joint_panels(fig, where, result, names, t_k):
    """One plot per joint (deg): the reference model, the trajectory and the position, with
    the moment of the 3D panel (t_k, s) marked."""
    t = result.t
    joints = where.subgridspec(2, 4)
    for j, name in enumerate(names):
        ax = fig.add_subplot(joints[j // 4, j % 4])
        ax.plot(t, np.degrees(result.q_model[:, j]), lw=1.0, label='reference model')
        ax.plot(t, np.degrees(result.q_ref[:, j]), lw=0.8, ls='--', label='trajectory')
        ax.plot(t, np.degrees(result.q[:, j]), lw=0.8, label='position')
        ax.axvline(t_k, color='k', lw=0.5)
        ax.set_title(f'{name} (deg)', fontsize=9)
        ax.tick_params(labelsize=7)
        if j == 0:
            ax.legend(fontsize=6)


def _signal_panels(fig, grid, result, names):
    """The tracking error (deg), the commanded and applied torque and the plant's friction
    (N m), every joint in each, on the third row of the grid."""
    t = result.t
    panels = [('tracking error (deg)', np.degrees(result.q_model - result.q)),
              ('commanded torque (N m)', result.tau_cmd),
              ('applied torque (N m)', result.tau_applied),
              ('plant friction (N m)', result.tau_friction)]
    for (title, data), where in zip(panels, (grid[2, 0:2], grid[2, 2], grid[2, 3],
                                             grid[2, 4])):
        ax = fig.add_subplot(where)
        for j, name in enumerate(names):
            ax.plot(t, data[:, j], lw=0.8, label=name)
        ax.set_title(title, fontsize=10)
        ax.tick_params(labelsize=7)
        if where is not None and title.startswith('tracking'):
            ax.legend(fontsize=6, ncol=2)


def _diagnostics_panel(ax, bag, result):
    """Each node's diagnostic level over the run, as Foxglove's diagnostics panel colours
    it."""
    from exo_rmrctc.analysis.report import statuses
    t = result.t
    found = statuses(bag)
    nodes = sorted({name for _t, name, _l, _m in found})
    t0 = result.meta.get('t0_ns', 0)
    for row, node in enumerate(nodes):
        # each status holds until the node's next one (in lockstep, sim time runs faster
        # than the 1 Hz of wall time the reports come at)
        own = [((log_ns - t0) * 1e-9, level) for log_ns, name, level, _m in found
               if name == node]
        for (at_s, level), (until, _next) in zip(own, own[1:] + [(t[-1], None)]):
            ax.barh(row, max(until - at_s, 0.02), left=at_s, height=0.6,
                    color=_LEVEL_COLORS.get(level, 'k'))
    ax.set_yticks(range(len(nodes)), nodes, fontsize=8)
    ax.set_xlim(t[0], t[-1])
    ax.set_title("diagnostics: each node's level (" + ', '.join(
        f'{name} {color}' for name, color in (('OK', 'green'), ('WARN', 'amber'),
                                               ('ERROR', 'red'), ('STALE', 'grey')))
        + ')', fontsize=10)

"""Figures like the paper's Figs 12-19, drawn from a RunResult (never by running anything)."""
import pathlib

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import LogLocator  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from matplotlib.ticker import NullLocator  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ['figures']


def _grid(result, title):
    fig, axes = plt.subplots(len(result.joint_names), 1, sharex=True,
                             figsize=(10, 1.6 * len(result.joint_names) + 1.0))
    fig.suptitle(title)
    for ax, name in zip(axes, result.joint_names):
        ax.set_title(name, fontsize=9, loc='left')
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel('time [s]')
    return fig, axes


def figures(result, out_dir):
    """Write tracking.png, error.png, torque.png and friction.png; returns their paths."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = result.t
    label = f'{result.meta.get("controller", "?")}, {result.meta.get("scenario", "?")}'
    paths = []

    fig, axes = _grid(result, f'Reference and plant output ({label})')
    for j, ax in enumerate(axes):
        ax.plot(t, np.degrees(result.q_ref[:, j]), label='reference', lw=1.2)
        ax.plot(t, np.degrees(result.q[:, j]), '--', label='plant', lw=1.0)
        ax.set_ylabel('q [deg]')
    axes[0].legend(loc='upper right', fontsize=8)
    paths.append(_save(fig, out / 'tracking.png'))

    fig, axes = _grid(result, f'Tracking error, plant - reference ({label})')
    for j, ax in enumerate(axes):
        ax.plot(t, np.degrees(result.error[:, j]), lw=0.8)
        ax.set_ylabel('error [deg]')
    paths.append(_save(fig, out / 'error.png'))

    fig, axes = _grid(result, f'Joint torque: model tau_M and plant ({label})')
    for j, ax in enumerate(axes):
        if np.isfinite(result.tau_model[:, j]).any():
            ax.plot(t, result.tau_model[:, j], label='model tau_M', lw=1.0)
        ax.plot(t, result.tau_applied[:, j], label='plant (applied)', lw=0.8)
        ax.set_ylabel('torque [N m]')
    axes[0].legend(loc='upper right', fontsize=8)
    paths.append(_save(fig, out / 'torque.png'))

    fig, axes = _grid(result, f'Plant joint friction torque ({label})')
    for j, ax in enumerate(axes):
        ax.plot(t, result.tau_friction[:, j], lw=0.8)
        ax.set_ylabel('friction [N m]')
    paths.append(_save(fig, out / 'friction.png'))
    return paths


def _save(fig, path, tight=True):
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def histograms(study, out_dir):
    """Fig. 20's analogue: per joint, the error histogram of each sweep (all its runs), one
    figure per scenario (histograms_<scenario>.png); returns the paths."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = study.joint_names
    paths = []
    for scenario in study.scenarios:
        sweeps = study.sweeps(scenario)
        fig, axes = plt.subplots(len(names), len(sweeps), figsize=(3.2 * len(sweeps),
                                                                   1.7 * len(names) + 1.0),
                                 squeeze=False)
        fig.suptitle(f'Tracking error histograms per sweep ({study.controller}, {scenario})')
        for c, sweep in enumerate(sweeps):
            pooled = np.concatenate(list(study.errors[scenario][sweep].values()), axis=0)
            for j, name in enumerate(names):
                ax = axes[j, c]
                # one artist per histogram (bars would be 80 patches each, whose layout
                # and drawing cost most of the robustness command's time)
                counts, edges = np.histogram(pooled[:, j], bins=80)
                ax.stairs(counts, edges, fill=True, baseline=0.5, color=f'C{c}')
                ax.set_yscale('log')
                # a log axis' default minor ticks are hundreds of artists per figure
                ax.yaxis.set_major_locator(LogLocator(numticks=4))
                ax.yaxis.set_minor_locator(NullLocator())
                ax.xaxis.set_major_locator(MaxNLocator(4))
                ax.set_title(f'{name}, {sweep}', fontsize=8, loc='left')
                ax.tick_params(labelsize=7)
            axes[-1, c].set_xlabel('error [deg]')
        # fixed spacing: tight_layout measures every tick label of the 70 axes again
        fig.subplots_adjust(left=0.05, right=0.98, bottom=0.05, top=0.94, wspace=0.3,
                            hspace=0.65)
        paths.append(_save(fig, out / f'histograms_{scenario}.png', tight=False))
    return paths

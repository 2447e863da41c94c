"""Figures of merit of a RunResult: the summary.json of `simulate` and `report`."""
import json
import math

import numpy as np

__all__ = ['summary', 'write_summary', 'PAPER_MAX_ERROR_DEG', 'safe_torque_rows']

# Section 5 of the paper: max |tracking error| per joint (deg), RMRCTC, nominal subject.
PAPER_MAX_ERROR_DEG = {'sequential': (0.38, 0.68, 0.12, 0.29, 0.19, 0.17, 0.16),
                       'simultaneous': (0.38, 0.65, 0.22, 0.33, 0.13, 0.16, 0.17)}


def _finite_max_abs(x):
    x = np.abs(x[np.isfinite(x)])
    return float(x.max()) if x.size else None


def summary(result):
    """Per joint (by name): max/RMS |error| (plant - reference, deg), peak torque command and
    peak plant friction (N m); plus the run's scenario, controller and loop figures."""
    err = np.degrees(result.error)
    joints = {}
    for j, name in enumerate(result.joint_names):
        e = err[:, j][np.isfinite(err[:, j])]
        joints[name] = {
            'max_abs_error_deg': float(np.abs(e).max()) if e.size else None,
            'rms_error_deg': float(math.sqrt(np.mean(e * e))) if e.size else None,
            'peak_torque_nm': _finite_max_abs(result.tau_cmd[:, j]),
            'peak_friction_nm': _finite_max_abs(result.tau_friction[:, j]),
        }
    meta = {k: v for k, v in result.meta.items() if (isinstance(v, (str, int, float, bool, list))
            or v is None) and k != 'recording'}
    return {'scenario': result.meta.get('scenario'), 'controller': result.meta.get('controller'),
            'duration_s': result.duration, 'samples': int(len(result.t)), 'joints': joints,
            'meta': meta, 'recording': result.meta.get('recording', {}),
            'rows_without_fresh_reference': result.meta.get('rows_without_fresh_reference', 0)}


def write_summary(result, path, run=None):
    """summary.json of a run, with `run` (what the launcher saw of it: whether it failed,
    and its crashes) where given."""
    data = summary(result)
    if run is not None:
        data['run'] = run
    with open(path, 'w') as f:
        json.dump(data, f, indent=2)
    return data


def safe_torque_rows(result, damping, effort_limit):
    """Per row k of a run (all but the last): whether the torque applied over [t_k, t_k+1]
    was the safe torque -D qd (core.safety.supervisor.damping_torque). The plant evaluates it
    with the velocity at the start of each of its steps, which the rows sample only once per
    period (and after a stall one row spans several steps), so a row matches within D times
    the range of the velocity over it and its two neighbours."""
    from exo_rmrctc.core.safety.supervisor import damping_torque
    damping = np.asarray(damping, dtype=float)
    qd = result.qd
    expected = damping_torque(qd[:-1], damping, effort_limit)
    padded = np.concatenate([qd[:1], qd, qd[-1:]])
    around = np.stack([padded[:-3], padded[1:-2], padded[2:-1], padded[3:]])   # k-1 .. k+2
    slack = damping * (around.max(axis=0) - around.min(axis=0)) + 1e-6
    return np.all(np.abs(result.tau_applied[:-1] - expected) <= slack, axis=1)

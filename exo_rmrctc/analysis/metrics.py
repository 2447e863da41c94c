"""Figures of merit of a RunResult: the summary.json of `simulate` and `report`."""
import json
import math

import numpy as np

__all__ = ['summary', 'write_summary', 'PAPER_MAX_ERROR_DEG', 'safe_torque_rows',
           'run_period', 'torque_quality', 'TORQUE_KEYS', 'TORQUE_AFTER_S', 'TORQUE_WINDOW_S']

# Section 5 of the paper: max |tracking error| per joint (deg), RMRCTC, nominal subject.
PAPER_MAX_ERROR_DEG = {'sequential': (0.38, 0.68, 0.12, 0.29, 0.19, 0.17, 0.16),
                       'simultaneous': (0.38, 0.65, 0.22, 0.33, 0.13, 0.16, 0.17)}


def _finite_max_abs(x):
    x = np.abs(x[np.isfinite(x)])
    return float(x.max()) if x.size else None


# The torque figures leave out the start transient, and their band is above a moving mean of
# this width (torque_quality says why).
TORQUE_AFTER_S = 0.5
TORQUE_WINDOW_S = 0.02
TORQUE_KEYS = ('max_torque_step_nm', 'p99_torque_step_nm', 'torque_hf_rms_nm')


def run_period(result):
    """The run's base period (s): its meta's base_period_s, else the median step of its
    stamps (a recording of the graph)."""
    period = result.meta.get('base_period_s')
    if period:
        return float(period)
    if len(result.t) < 2:
        raise ValueError(f'a run must have two rows or a base_period_s to have a period '
                         f'(rows: {len(result.t)})')
    return float(np.median(np.diff(result.t)))


def torque_quality(result, after_s=TORQUE_AFTER_S, window_s=TORQUE_WINDOW_S):
    """How smooth the torque command is, per joint: what a person wearing the leg meets as
    noise, heat and buzz, and the tracking error hides.

    Over the rows from `after_s` after the first on (the first 0.5 s by default are the start
    transient, left out as the errors' after-start figures leave it out):

    * max_torque_step_nm, p99_torque_step_nm : the largest and the 99th percentile of
      |tau_cmd[k] - tau_cmd[k-1]| over consecutive rows, one base period apart (after a gap
      in a recording, the change across it, which the actuator meets in one period after
      a held command);
    * torque_hf_rms_nm : the RMS of tau_cmd minus its centred moving mean over the 2h + 1
      rows within +-window_s / 2 (h = round(window_s / (2 period)), the run's own period,
      run_period), on the rows whose window lies inside the span (h rows trimmed at each
      end). A 20 ms mean passes the motion a person makes and the loops' tracking of it and
      leaves out what lies above about 20 Hz: its -3 dB point is 0.443 / window_s (22 Hz at
      20 ms; 21 Hz for its 21 rows at 1 ms), so the deviation holds half the power of a
      36 Hz component and, from 1 / window_s = 50 Hz up, all of it within the mean's side
      lobes (x0.87 to x1.22).

    Returns {key of TORQUE_KEYS: (m,) ndarray, N m}, NaN for a joint without a finite step or
    a whole window in the span (a run shorter than after_s + window_s).
    """
    period = run_period(result)
    if not (math.isfinite(after_s) and after_s >= 0):
        raise ValueError(f'after_s must be >= 0 (after_s: {after_s})')
    if not (math.isfinite(window_s) and window_s >= 2 * period):
        raise ValueError(f'window_s must be >= two periods ({2 * period:g} s) '
                         f'(window_s: {window_s})')
    t = np.asarray(result.t, dtype=float)
    tau = result.tau_cmd[t - t[0] >= after_s - 1e-6 * period] if len(t) else result.tau_cmd
    m = tau.shape[1]
    out = {key: np.full(m, np.nan) for key in TORQUE_KEYS}
    steps = np.abs(np.diff(tau, axis=0))
    h = int(round(window_s / (2 * period)))
    if len(tau) > 2 * h:
        mean = np.lib.stride_tricks.sliding_window_view(tau, 2 * h + 1, axis=0).mean(axis=-1)
        deviation = tau[h:len(tau) - h] - mean
    else:
        deviation = np.empty((0, m))
    for j in range(m):
        s = steps[:, j][np.isfinite(steps[:, j])]
        if s.size:
            out['max_torque_step_nm'][j] = s.max()
            out['p99_torque_step_nm'][j] = np.percentile(s, 99)
        d = deviation[:, j][np.isfinite(deviation[:, j])]
        if d.size:
            out['torque_hf_rms_nm'][j] = math.sqrt(np.mean(d * d))
    return out


def _finite_or_none(x):
    return float(x) if np.isfinite(x) else None


def summary(result):
    """Per joint (by name): max/RMS |error| (plant - reference, deg), peak torque command and
    peak plant friction (N m), and the torque command's steps and RMS above about 20 Hz after
    the start transient (N m, torque_quality; 'torque_quality' says over what); plus the run's
    scenario, controller and loop figures."""
    err = np.degrees(result.error)
    quality = torque_quality(result) if len(result.t) >= 2 else None
    joints = {}
    for j, name in enumerate(result.joint_names):
        e = err[:, j][np.isfinite(err[:, j])]
        joints[name] = {
            'max_abs_error_deg': float(np.abs(e).max()) if e.size else None,
            'rms_error_deg': float(math.sqrt(np.mean(e * e))) if e.size else None,
            'peak_torque_nm': _finite_max_abs(result.tau_cmd[:, j]),
            'peak_friction_nm': _finite_max_abs(result.tau_friction[:, j]),
        }
        for key in TORQUE_KEYS:
            joints[name][key] = _finite_or_none(quality[key][j]) if quality else None
    meta = {k: v for k, v in result.meta.items() if (isinstance(v, (str, int, float, bool, list))
            or v is None) and k != 'recording'}
    return {'scenario': result.meta.get('scenario'), 'controller': result.meta.get('controller'),
            'plant_state': result.meta.get('plant_state'), 'duration_s': result.duration,
            'samples': int(len(result.t)), 'joints': joints,
            'torque_quality': {'after_s': TORQUE_AFTER_S, 'moving_mean_s': TORQUE_WINDOW_S,
                               'period_s': run_period(result) if quality else None},
            'meta': meta, 'recording': result.meta.get('recording', {}),
            'rows_without_fresh_reference': result.meta.get('rows_without_fresh_reference', 0)}


def write_summary(result, path, run=None, bag=None):
    """summary.json of a run, with `run` (what the launcher saw of it: whether it failed,
    and its crashes) and `bag` (what its bag was: whole, or its damage) where given."""
    data = summary(result)
    if run is not None:
        data['run'] = run
    if bag is not None:
        data['bag'] = bag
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

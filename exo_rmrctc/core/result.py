"""RunResult: one type for an offline simulation and for a recorded bag.

Every report (summary.json, figures, the robustness statistics) takes a RunResult, so it
works the same on both. Row k holds what was true at time t[k]: the reference, the model
signal the fast loop used, the plant's state, the command computed from that state, and
the plant's friction over the period that follows. Arrays are (n, 7), SI units; a field
the source did not carry (e.g. friction from real hardware, the model under CTC) is NaN.
"""
from dataclasses import dataclass
from dataclasses import field

import numpy as np

__all__ = ['RunResult', 'FIELDS']

FIELDS = ('q_ref', 'qd_ref', 'qdd_ref', 'q_model', 'qd_model', 'qdd_model', 'tau_model', 'q',
          'qd', 'tau_cmd', 'tau_applied', 'tau_friction')


@dataclass
class RunResult:
    """Time series of one run.

    t : (n,) s; joint_names : 7 names; q_ref, qd_ref, qdd_ref : reference (rad, rad/s,
    rad/s^2); q_model, qd_model : the model signal the fast loop used; qdd_model, tau_model :
    the acceleration and tau_M of the latest model tick (held); q, qd : plant state;
    tau_cmd : command; tau_applied : torque the plant applied (after actuator saturation);
    tau_friction : plant friction torque (N m). meta : scenario, controller, configuration,
    loop statistics.
    """

    t: np.ndarray
    joint_names: tuple
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    q_model: np.ndarray
    qd_model: np.ndarray
    qdd_model: np.ndarray
    tau_model: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau_cmd: np.ndarray
    tau_applied: np.ndarray
    tau_friction: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.t)
        for name in FIELDS:
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n, len(self.joint_names)):
                raise ValueError(f'RunResult.{name} must be ({n}, {len(self.joint_names)}) '
                                 f'({name}.shape: {arr.shape})')
            setattr(self, name, arr)

    @classmethod
    def allocate(cls, t, joint_names, meta=None):
        """A result of len(t) rows filled with NaN, for a simulator to write into."""
        n, m = len(t), len(joint_names)
        arrays = {name: np.full((n, m), np.nan) for name in FIELDS}
        return cls(np.asarray(t, dtype=float), tuple(joint_names), meta=dict(meta or {}),
                   **arrays)

    @property
    def error(self):
        """Tracking error, plant minus reference (rad), (n, 7)."""
        return self.q - self.q_ref

    @property
    def duration(self):
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

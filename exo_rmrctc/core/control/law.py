"""The joint-law seam: what a joint-level control law (loop 2) provides to the loops that run
it, the offline simulator and the gain analysis, as core/plants/engines.py says it for the
plant engines.

A law is a class of this interface and a row of core/control/laws.py, which names the class
and the parameters only that law reads. The joint controller's loop (core/loops/controller.py)
and the offline simulator (core/simulator.py) build it through the row and step it; the gain
report (analysis/gain_report.py) asks it for its sampled loop (core/tuning/sampled.py). None of
them branches on which law it is.
"""
from typing import Protocol

import numpy as np

from exo_rmrctc.core.model.kinematics import N_JOINTS

__all__ = ['JointLaw', 'gain_array']


class JointLaw(Protocol):
    """A joint-level control law, stepped once per base period with the latest model sample.

    needs_mass : whether each model sample must carry the model's mass matrix.
    kernel_args : the ControllerArgs record that core/control/joint.controller_kernel steps, for
        loops compiled around that kernel (the offline simulator's); None for a law that is
        stepped from Python only.
    hold : use the model tick's values unchanged between ticks (for comparison; a law with
        no model between ticks ignores it).
    model_position, model_velocity : (7,) rad, rad/s, what the law followed at its last step
        (the model's motion, or the reference for CTC): the following-error check reads them.
    """

    needs_mass: bool
    kernel_args: object
    hold: bool
    model_position: np.ndarray
    model_velocity: np.ndarray

    @classmethod
    def build(cls, row, p, friction, model):
        """The law of row (core/control/laws.Law) from the joint_controller parameters p;
        friction : the FrictionModel of tau_f; model : the controller's LowerLimbModel."""

    @classmethod
    def needs_mass_for(cls, row):
        """Whether the law of row needs the model's mass matrix in each sample (asked before
        it is built: the reference model then hands it on)."""

    @classmethod
    def sampled_loop(cls, row, p):
        """The law's loop as the stability analysis models it (core/tuning/sampled.py), from
        the joint_controller parameters p."""

    def step(self, t, sample, q, qd):
        """Torque command (7,) N m at time t (s) from the latest ModelSample and the measured
        q (rad), qd (rad/s)."""

    def reset(self):
        """Forget the state kept between steps (integral, observer), as after a safe period."""

    def set_gains(self, kp=None, ki=None, kv=None):
        """Run-time change of the feedback gains (validated), in place."""

    def figures(self):
        """The law's own figures for a run's meta ({name: value}, JSON-ready)."""


def gain_array(name, value):
    """A (7,) array of finite gains >= 0 from a scalar or 7 values; ValueError naming it."""
    g = np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (N_JOINTS,)))
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ValueError(f'{name} must be 7 finite values >= 0 ({name}: {value})')
    return g.copy()

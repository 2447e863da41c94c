"""The plant seam: what a simulated leg provides to the loops that drive it, and the engines
by name.

The offline simulator (core/simulator.py) and the plant simulator node's loop
(core/loops/plant.py) build their plant here, from the configuration's
`plant_simulator: engine`, and use only the PlantEngine interface. A new engine is one module
with a class of that interface and one line in ENGINES. A real leg sits behind the same
topics instead, with its own driver (docs/hardware.md); the safety every driver needs is
core/safety/actuator_guard.py.
"""
import importlib
from typing import Protocol

import numpy as np

__all__ = ['PlantEngine', 'ENGINES', 'ENGINE_NAMES', 'make_plant']


class PlantEngine(Protocol):
    """A simulated leg, stepped with the torque held over each period.

    q, qd : (7,) rad, rad/s, the state now; the same arrays for the engine's lifetime (the
        loops and the encoder hold them), updated in place by reset() and step().
    applied : (7,) N m the actuators applied over the last step (the command, saturated).
    friction_torque : (7,) N m the joint friction over the last step, along the velocity.
    substeps : the integration steps the last step() took (1 for a single step).
    dt : s, the period step() integrates by default.
    """

    name: str
    dt: float
    q: np.ndarray
    qd: np.ndarray
    applied: np.ndarray
    friction_torque: np.ndarray
    substeps: int

    def reset(self, q0, qd0=None):
        """Start from pose q0 (rad) and velocity qd0 (rad/s, default at rest)."""

    def warm_up(self):
        """Load whatever the first step would load (compiled code), leaving the state as it
        is: a real-time loop must not stall on it inside a period."""

    def step(self, tau, h=None):
        """Apply tau (7,) N m over h s (default dt); returns friction_torque."""

    def statistics(self):
        """The engine's own figures for /diagnostics ({name: value})."""

    @classmethod
    def build(cls, model, friction, dt, plant_params):
        """The engine for a LowerLimbModel and its FrictionModel, stepping dt s, with the
        plant_simulator section's actuator and end-stop parameters."""


# engine name -> (module, class); each class has build(model, friction, dt, plant_params),
# taking from the plant_simulator section what it has a use for
ENGINES = {
    'builtin': ('exo_rmrctc.core.plants.builtin', 'Plant'),
    'mujoco': ('exo_rmrctc.core.plants.mujoco_engine', 'MujocoPlant'),
}
ENGINE_NAMES = tuple(ENGINES)


def make_plant(engine, model, friction, dt, plant_params):
    """The PlantEngine named `engine` (ENGINES) for the plant's model and friction, with the
    actuator and end-stop parameters of the plant_simulator section `plant_params`. The
    engine's module is imported only when it is asked for: importing MuJoCo would lengthen
    the start-up of every run that does not use it."""
    if engine not in ENGINES:
        raise ValueError(f'engine must be one of {list(ENGINES)} (engine: {engine!r})')
    module, cls = ENGINES[engine]
    return getattr(importlib.import_module(module), cls).build(
        model, friction, dt, plant_params)

"""The leg in MuJoCo: an independent physics engine behind the same plant seam (engines.py).

Built from the project's URDF (core/model/urdf.py) as MuJoCo's URDF compiler reads it, then set up
as the built-in plant (core/plants/builtin.py) models the leg:
- torque actuators (motor, gear 1) saturated at effort_limit;
- contacts off: the leg touches nothing, as in the built-in plant;
- end stops as joint limits STOP_MARGIN_DEG beyond the URDF's range of motion, critically
  damped, as stiff as the built-in plant's where MuJoCo's soft constraints allow: a time
  constant of at least two steps (MuJoCo's own stability rule for solref);
- friction from MuJoCo's own joint terms, where they are the model's: `damping` is the
  viscous f and `frictionloss` the Coulomb level T_C, both handled implicitly (the viscous
  term by the implicitfast integrator, the Coulomb one as a friction constraint), so the
  1 kHz step is stable however steep the friction. Eq 41's Stribeck hump above T_C,
  (T_brk - T_C) around w_brk, has no MuJoCo term and is left out: applied as a generalised
  force it would be explicit, and at the breakaway velocities of the study its slope (about
  108 T_peak per rad/s at w_brk = 0.01 rad/s) exceeds what an explicit 1 kHz step survives
  by orders of magnitude (core/plants/builtin.py). The two engines' friction therefore differs near
  zero velocity only: by the hump, and by MuJoCo's friction loss, which holds any torque up
  to T_C at rest where Eq 41 is smooth (up to T_brk + T_C for a few ms at a reversal);
  test/core/plants/test_mujoco_engine.py states the tracking tolerance this gives.

The URDF is compiled with MuJoCo's stock options for a URDF (no <mujoco> extension, no bound on
mass or inertia): every moving link has its own mass (core/model/dynamics.py, the beads), so
what MuJoCo builds is the file as any user loads it with `mujoco.MjModel.from_xml_path`. The
setup above is then made on the MjSpec (options, joints, actuators), which a URDF cannot
state; none of it changes a body's mass or inertia.
"""
import math

import mujoco
import numpy as np

from exo_rmrctc.core.model.kinematics import DEFAULT_VELOCITY_LIMIT
from exo_rmrctc.core.model.kinematics import GRAVITY
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.kinematics import STOP_MARGIN_DEG
from exo_rmrctc.core.plants.builtin import STOP_PENETRATION

__all__ = ['MujocoPlant', 'mujoco_model']

# MuJoCo's soft constraints need a time constant of at least two steps to stay stable
MIN_TIMECONST_STEPS = 2.0


def mujoco_model(model, friction, dt, effort_limit, end_stops=True):
    """The compiled mujoco.MjModel of the leg: model a LowerLimbModel (the plant's subject),
    friction its FrictionModel, dt the step (s), effort_limit (7,) N m."""
    effort = np.broadcast_to(np.asarray(effort_limit, dtype=float), (len(JOINT_NAMES),))
    spec = mujoco.MjSpec.from_string(
        model.to_urdf(effort_limit=effort, velocity_limit=DEFAULT_VELOCITY_LIMIT))
    spec.option.timestep = dt
    spec.option.gravity = (0.0, 0.0, -GRAVITY)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # no contacts (the leg touches nothing); one kinematic tree, so no islands; and no
    # silent reset to the initial pose when the state diverges: a NaN must reach the checks
    flags = mujoco.mjtDisableBit
    spec.option.disableflags |= flags.mjDSBL_CONTACT | flags.mjDSBL_ISLAND | \
        flags.mjDSBL_AUTORESET
    lower, upper = position_limits()
    margin = math.radians(STOP_MARGIN_DEG)
    inertia = np.diag(model.mass_matrix(np.zeros(len(JOINT_NAMES))))
    for j, name in enumerate(JOINT_NAMES):
        joint = spec.joint(name)
        joint.damping = (float(friction.viscous[j]), 0.0, 0.0)   # linear, then higher orders
        joint.frictionloss = float(friction.coulomb[j])
        joint.solref_friction = (MIN_TIMECONST_STEPS * dt, 1.0)
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE if end_stops else \
            mujoco.mjtLimited.mjLIMITED_FALSE
        joint.range = (lower[j] - margin, upper[j] + margin)
        # the built-in stop's natural frequency: full torque presses STOP_PENETRATION in
        stiffness = max(effort[j], 10.0) / STOP_PENETRATION
        timeconst = max(MIN_TIMECONST_STEPS * dt, 1.0 / math.sqrt(stiffness / inertia[j]))
        joint.solref_limit = (timeconst, 1.0)
        actuator = spec.add_actuator(name=name, target=name,
                                     trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = (-effort[j], effort[j])
    return spec.compile()


class MujocoPlant:
    """The simulated leg in MuJoCo, with the built-in Plant's interface (core/plants/engines.py).

    State q, qd (rad, rad/s) in the configured joint order; step(tau, h) applies tau (7,)
    N m, saturated at effort_limit, over h s (default dt) in one MuJoCo step; applied is
    the torque the actuators applied, friction_torque the joint friction over the step
    (damping and friction loss, the sign of the built-in plant's: along the velocity)."""

    name = 'mujoco'

    def __init__(self, model, friction, dt, effort_limit, end_stops=True):
        self.dt = float(dt)
        self.model = m = mujoco_model(model, friction, self.dt, effort_limit, end_stops)
        self.data = d = mujoco.MjData(m)
        n = len(JOINT_NAMES)
        # the URDF's chain gives joints, dofs and actuators in the configured order, so the
        # state is MuJoCo's own arrays, read without a copy per step
        order = [(m.jnt_qposadr[m.joint(j).id], m.jnt_dofadr[m.joint(j).id], m.actuator(j).id)
                 for j in JOINT_NAMES]
        if order != [(i, i, i) for i in range(n)] or m.nq != n or m.nv != n:
            raise ValueError(f'the MuJoCo model must hold the {n} joints in order, one dof '
                             f'and one actuator each (qpos, dof, actuator: {order})')
        self.q, self.qd = d.qpos, d.qvel          # views of MuJoCo's state
        self.effort_limit = np.array(m.actuator_ctrlrange[:, 1])
        self.applied = np.zeros(n)
        self.friction_torque = np.zeros(n)
        # the friction-loss constraints are the first rows of MuJoCo's constraint arrays
        # (there are no equalities), one per dof with a friction loss, in dof order
        self._friction_dofs = np.flatnonzero(m.dof_frictionloss > 0)
        self.solver_iterations = 0
        self.substeps = 1              # one MuJoCo step per step()

    @classmethod
    def build(cls, model, friction, dt, p):
        """The plant seam's constructor (engines.py): p, the plant_simulator section."""
        return cls(model, friction, dt, p['effort_limit'], end_stops=p['end_stops'])

    def reset(self, q0, qd0=None):
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q0
        self.data.qvel[:] = 0.0 if qd0 is None else qd0
        mujoco.mj_forward(self.model, self.data)

    def warm_up(self):
        """Nothing compiles at a first step here; one step on a copy checks the model."""
        mujoco.mj_step(self.model, mujoco.MjData(self.model))

    def step(self, tau, h=None):
        m, d = self.model, self.data
        m.opt.timestep = self.dt if h is None else float(h)
        d.ctrl[:] = tau
        mujoco.mj_step(m, d)
        self.applied[:] = d.actuator_force
        # the damping and friction-loss forces of the step just taken (computed at its
        # start), as the torque the friction exerts against the motion
        friction = self.friction_torque
        np.negative(d.qfrc_damper, out=friction)
        friction[self._friction_dofs] -= d.efc_force[:len(self._friction_dofs)]
        self.solver_iterations = int(d.solver_niter[0])
        return friction

    def statistics(self):
        return {'plant_engine': self.name, 'plant_solver_iterations': self.solver_iterations}

"""The workspaces the sampled loops are checked and designed over (core/tuning/stability.py):
the mass matrices of every subject x pose a loop must cover, from the range of motion, the
protocol's trajectories, Table 6's corners and the payloads at the foot."""
from dataclasses import dataclass
import itertools

import numpy as np

from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.model.kinematics import position_limits

__all__ = ['Workspace', 'range_of_motion_poses', 'design_workspace', 'observer_workspace',
           'OBSERVER_PAYLOADS_KG']

# The payloads at the foot the observer's workspace covers, each entered into the model.
OBSERVER_PAYLOADS_KG = (0.0, 2.5, 5.0)


@dataclass
class Workspace:
    """The mass matrices M(q) the gains must cover (every subject x pose), with the per-joint
    inertia range [J_min, J_max] of their diagonals and their inverses for the coupled
    analysis. The coupled loop must be stable with the gain margin on every case but those
    listed in `nominal`, which need only be stable at the nominal gains."""

    mass_matrices: list
    nominal: tuple = ()

    def __post_init__(self):
        diag = np.array([np.diag(m) for m in self.mass_matrices])
        self.j_min, self.j_max = diag.min(axis=0), diag.max(axis=0)
        self.inverse = [np.linalg.inv(m) for m in self.mass_matrices]


def range_of_motion_poses(levels=3):
    """Poses spanning the whole range of motion: every combination of `levels` evenly spaced
    angles from each joint's lower to its upper limit (kinematics.position_limits), for every
    joint but hip abduction, which no inertia depends on (it turns the whole chain about
    the base axis), held at 0."""
    lower, upper = position_limits()
    axes = [np.linspace(lower[j], upper[j], levels) for j in range(1, len(lower))]
    return [np.array([0.0, *combo]) for combo in itertools.product(*axes)]


def design_workspace(model_subject, trajectories, payload_kg=5.0, step_s=0.25, poses=(),
                     weighting='none'):
    """Workspace of the distinct poses the trajectories visit (every step_s) and `poses`, for
    the model subject, the model subject carrying payload_kg at the foot, and the corners of
    Table 6 (150-200 lb x 50-75 in). The gain margin covers model error on the subject the
    controller is tuned for (and its payload); the other subjects' coupled loops must be
    stable at nominal gains (docs/gains.md).
    weighting : 'none', the PID's torque drives M(q); 'model', the PID's acceleration goes
        through the model's mass matrix first, so the loop's inertia is M_model(q)^-1 M(q)."""
    subjects = [model_subject, model_subject.with_payload(payload_kg)]
    subjects += [Subject.from_weight_height(weight_lb=w, height_in=h)
                 for w in (150.0, 200.0) for h in (50.0, 75.0)]
    unique, seen = [], set()
    for q in [np.zeros(7)] + [q for traj in trajectories
                              for q in traj.sample(np.arange(0.0, traj.duration + 0.5 * step_s,
                                                             step_s))[0]] + list(poses):
        if q.tobytes() not in seen:      # a trajectory given twice adds nothing
            seen.add(q.tobytes())
            unique.append(q)
    models = [LowerLimbModel(s) for s in subjects]
    matrices = [m.mass_matrix(q) for m in models for q in unique]
    if weighting == 'model':
        own = [models[0].mass_matrix(q) for q in unique]
        matrices = [np.linalg.solve(own[i % len(unique)], m) for i, m in enumerate(matrices)]
    elif weighting != 'none':
        raise ValueError(f"weighting must be 'none' or 'model' (weighting: {weighting!r})")
    workspace = Workspace(matrices,
                          nominal=tuple(range(2 * len(unique), len(models) * len(unique))))
    if weighting == 'model':
        # M_model^-1 M is similar to a symmetric positive matrix: its eigenvalues, not its
        # diagonal (which can go negative between unlike subjects), bound what each joint's
        # loop sees
        eig = np.concatenate([np.linalg.eigvals(m).real for m in matrices])
        workspace.j_min = np.full(7, eig.min())
        workspace.j_max = np.full(7, eig.max())
    workspace.poses = unique                     # case i: subject i // n, pose i % n
    workspace.subjects = [s.label for s in subjects]
    return workspace


def observer_workspace(model_subject, trajectories, step_s=0.25, poses=(),
                       payloads=OBSERVER_PAYLOADS_KG):
    """Workspace of the observer's loop (rmrctc-observer): for each payload (kg, weighed and
    entered into the model), the model subject carrying it and the corners of Table 6
    carrying it, at the poses of design_workspace; the loop's plant is
    M_plant^-1 M_model, the PD's command being an acceleration through the model's mass
    matrix. The gain margin covers the tuned subject's cases; the others must be stable at
    nominal gains."""
    base = design_workspace(model_subject, trajectories, step_s=step_s, poses=poses)
    people = [model_subject] + [Subject.from_weight_height(weight_lb=w, height_in=h)
                                for w in (150.0, 200.0) for h in (50.0, 75.0)]
    matrices, nominal, labels = [], [], []
    for p in payloads:
        model = LowerLimbModel(model_subject.with_payload(p))
        own = [model.mass_matrix(q) for q in base.poses]
        for i, person in enumerate(people):
            plant = LowerLimbModel(person.with_payload(p))
            if i:
                nominal += range(len(matrices), len(matrices) + len(base.poses))
            matrices += [np.linalg.solve(own[k], plant.mass_matrix(q))
                         for k, q in enumerate(base.poses)]
            labels.append(plant.subject.label)
    workspace = Workspace(matrices, nominal=tuple(nominal))
    workspace.poses, workspace.subjects = base.poses, labels
    return workspace

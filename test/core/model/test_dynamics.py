import subprocess
import sys

import lagrange_reference as ref
import numpy as np
from poses import random_pose
import pytest

from exo_rmrctc.core import LowerLimbModel
from exo_rmrctc.core import Subject
from exo_rmrctc.core.model.kinematics import anatomical_sign
from exo_rmrctc.core.model.kinematics import GRAVITY

MODELS = ['paper_model', 'tall_model']


@pytest.fixture(params=MODELS)
def model(request):
    return request.getfixturevalue(request.param)


def test_mass_matrix_symmetric_positive_definite(model, rng):
    for _ in range(200):
        q = random_pose(rng)
        m = model.mass_matrix(q)
        np.testing.assert_allclose(m, m.T, atol=1e-14)
        eig = np.linalg.eigvalsh(m)
        # Positive definite everywhere but at the hip's gimbal singularity (next test), near
        # which the smallest eigenvalue falls like cos(q2)^2 (over 3000 poses of three
        # subjects, eig_min / cos(q2)^2 stayed above 1.1e-3 kg m^2).
        assert eig.min() > 5e-4 * np.cos(q[1]) ** 2, (q, eig)


def test_hip_gimbal_singularity_at_90_deg_flexion(paper_model):
    # With the hip flexed 90 deg the abduction axis (z0) and the thigh's rotation axis coincide:
    # both joints then move the leg alike, and M loses rank but for the beads of the two hip
    # links (core/model/dynamics.py), which that motion turns: qd = (1, 0, -1) / sqrt(2) spins
    # each at 1 / sqrt(2) rad/s, so the eigenvalue is one bead's inertia.  Away from it M is
    # well posed.
    from exo_rmrctc.core.model.dynamics import BEAD_INERTIA
    q = _anat(1, 90)
    eig = np.linalg.eigvalsh(paper_model.mass_matrix(q))
    assert eig.min() == pytest.approx(BEAD_INERTIA, rel=1e-4)
    assert np.linalg.eigvalsh(paper_model.mass_matrix(_anat(1, 60))).min() > 1e-3


def test_mass_matrix_equals_lagrange_jacobian_form(model, rng):
    for _ in range(10):
        q = random_pose(rng)
        np.testing.assert_allclose(model.mass_matrix(q), ref.mass_matrix(model, q),
                                   rtol=1e-10, atol=1e-12)


def test_gravity_equals_potential_gradient(model, rng):
    for _ in range(10):
        q = random_pose(rng)
        np.testing.assert_allclose(model.gravity(q), ref.gravity(model, q), atol=1e-7)


def test_coriolis_equals_christoffel_form(model, rng):
    for _ in range(5):
        q = random_pose(rng)
        qd = rng.uniform(-3, 3, 7)
        c = ref.coriolis_matrix(lambda x: ref.mass_matrix(model, x), q, qd)
        np.testing.assert_allclose(model.coriolis(q, qd), c @ qd, atol=1e-6)


def test_inverse_dynamics_decomposes(model, rng):
    for _ in range(20):
        q, qd, qdd = random_pose(rng), rng.uniform(-3, 3, 7), rng.uniform(-20, 20, 7)
        zero = np.zeros(7)
        np.testing.assert_allclose(model.inverse_dynamics(q, zero, zero), model.gravity(q),
                                   atol=1e-12)
        np.testing.assert_allclose(model.inverse_dynamics(q, qd, zero) - model.gravity(q),
                                   model.coriolis(q, qd), atol=1e-11)
        np.testing.assert_allclose(
            model.inverse_dynamics(q, qd, qdd),
            model.mass_matrix(q) @ qdd + model.coriolis(q, qd) + model.gravity(q), atol=1e-10)


def test_mdot_minus_2c_is_skew_symmetric(model, rng):
    for _ in range(5):
        q, qd = random_pose(rng), rng.uniform(-3, 3, 7)
        dm = ref.mass_matrix_derivatives(model.mass_matrix, q)
        m_dot = np.tensordot(qd, dm, axes=1)
        c = ref.coriolis_matrix(model.mass_matrix, q, qd)
        np.testing.assert_allclose(c @ qd, model.coriolis(q, qd), atol=1e-6)
        skew = m_dot - 2 * c
        np.testing.assert_allclose(skew, -skew.T, atol=1e-6)
        # the same identity as a scalar, with the core's own V: qd' M_dot qd = 2 qd' V
        assert qd @ m_dot @ qd == pytest.approx(2 * qd @ model.coriolis(q, qd), abs=1e-6)


def test_forward_and_inverse_dynamics_invert_each_other(model, rng):
    for _ in range(20):
        q, qd, tau = random_pose(rng), rng.uniform(-3, 3, 7), rng.uniform(-30, 30, 7)
        qdd = model.forward_dynamics(q, qd, tau)
        np.testing.assert_allclose(model.inverse_dynamics(q, qd, qdd), tau, atol=1e-9)


def _rk4_energy_drift(model, q, qd, h, steps):
    zero = np.zeros(7)

    def f(state):
        return np.concatenate([state[7:], model.forward_dynamics(state[:7], state[7:], zero)])

    def energy(state):
        return model.kinetic_energy(state[:7], state[7:]) + model.potential_energy(state[:7])

    x = np.concatenate([q, qd])
    e0 = energy(x)
    worst = 0.0
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, abs(energy(x) - e0))
    return worst, e0


def test_unforced_frictionless_motion_conserves_energy(paper_model, rng):
    # 1 s of free swinging from a random pose, RK4 at 0.1 ms: |E(t) - E(0)| < 1e-7 J
    # (the kinetic plus potential energy swing through several J, so this is 1e-8 relative).
    q, qd = random_pose(rng), rng.uniform(-2, 2, 7)
    drift, e0 = _rk4_energy_drift(paper_model, q, qd, 1e-4, 10000)
    assert drift < 1e-7, (drift, e0)


def _anat(joint, deg):
    q = np.zeros(7)
    q[joint] = anatomical_sign()[joint] * np.radians(deg)
    return q


def test_gravity_torques_by_hand(paper_model):
    s = paper_model.subject
    g = GRAVITY
    l1, l2 = s.thigh.length, s.shank.length
    mt, ms, mf = s.thigh.mass, s.shank.mass, s.foot.mass
    # hip flexed 90 deg, knee straight: the whole leg is a horizontal cantilever.  The foot CoM
    # lies at ankle height, forward of the ankle, so it adds no lever about the hip.
    hip = g * (mt * s.thigh.com + ms * (l1 + s.shank.com) + mf * (l1 + l2))
    knee = g * (ms * s.shank.com + mf * l2)
    tau = paper_model.gravity(_anat(1, 90))
    assert tau[1] == pytest.approx(hip, rel=1e-12)       # flexion torque holds the leg up
    assert tau[3] == pytest.approx(knee, rel=1e-12)      # holding needs extension: q4 > 0
    # standing: only the foot's forward CoM loads the hip, knee and ankle flexion joints.
    foot = g * mf * s.foot.com
    tau0 = paper_model.gravity(np.zeros(7))
    np.testing.assert_allclose(tau0[[1, 3, 5]], [foot, foot, foot], rtol=1e-12)
    np.testing.assert_allclose(tau0[[0, 2, 4, 6]], 0.0, atol=1e-12)
    # knee flexed 90 deg with the thigh vertical: the shank is horizontal behind the knee.  It
    # would fall into extension, so the knee holds it in flexion (q4 < 0); its weight behind
    # the hip would swing the leg forward, so the hip holds it in extension (q2 < 0).
    tau_k = paper_model.gravity(_anat(3, 90))
    assert tau_k[3] == pytest.approx(-g * (ms * s.shank.com + mf * l2), rel=1e-12)
    assert tau_k[1] == pytest.approx(-g * (ms * s.shank.com + mf * l2), rel=1e-12)


def test_the_beads_keep_the_legs_mass_and_gravity_and_add_only_their_inertia(model, rng):
    # The intermediate links carry beads whose mass comes out of a segment at the joint
    # centre (core/model/dynamics.py); against the same leg with the segments whole and the
    # intermediate links massless, G(q) and the mass are the same and M(q) differs by the
    # beads' own rotational inertia only.
    from exo_rmrctc.core.model import rigid_body
    from exo_rmrctc.core.model.dynamics import BEAD_INERTIA
    from exo_rmrctc.core.model.dynamics import BEAD_MASS
    s = model.subject
    moving = (model.mass > 0.0).sum()
    assert moving == 7 and np.count_nonzero(model.mass == BEAD_MASS) == 4
    assert model.total_mass() == pytest.approx(s.thigh.mass + s.shank.mass + s.foot.mass,
                                               rel=1e-14)
    mass, com, inertia = np.zeros(7), np.zeros((7, 3)), np.zeros((7, 3, 3))
    for link, seg, c in ((2, s.thigh, (0, 0, s.thigh.length - s.thigh.com)),
                         (4, s.shank, (0, 0, s.shank.length - s.shank.com)),
                         (6, s.foot, (-s.ankle_height, 0, s.foot.com))):
        mass[link], com[link] = seg.mass, c
        inertia[link] = np.diag([seg.inertia[2], seg.inertia[1], seg.inertia[0]])
    whole = model.params[:4] + (mass, com, inertia, model.gravity_vector)
    for _ in range(50):
        q = random_pose(rng)
        g, m = np.empty(7), np.empty((7, 7))
        rigid_body.inverse_dynamics(whole, q, np.zeros(7), np.zeros(7), 1.0, g)
        rigid_body.mass_matrix(whole, q, m)
        np.testing.assert_allclose(model.gravity(q), g, rtol=1e-12, atol=1e-12)
        # each bead's inertia reaches M(q) through at most 6 joints' axes
        assert np.abs(model.mass_matrix(q) - m).max() <= 6 * 4 * BEAD_INERTIA
        assert np.abs(model.mass_matrix(q) - m).max() > 0.0
    assert BEAD_MASS > 0.0


def test_payload_raises_gravity_torque_by_its_moment(paper_model):
    loaded = LowerLimbModel(Subject.paper().with_payload(3.0))
    q = _anat(1, 90)
    s = paper_model.subject
    extra = GRAVITY * 3.0 * (s.thigh.length + s.shank.length)
    assert loaded.gravity(q)[1] - paper_model.gravity(q)[1] == pytest.approx(extra, rel=1e-12)


def test_inputs_are_validated(paper_model):
    with pytest.raises(ValueError, match='qd'):
        paper_model.coriolis(np.zeros(7), np.zeros(3))


def test_core_imports_without_ros():
    code = ('import sys, exo_rmrctc.core, exo_rmrctc.core.model.dynamics, '
            'exo_rmrctc.core.model.urdf; '
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "std_msgs", "sensor_msgs", "matplotlib")]; '
            'print(bad); sys.exit(1 if bad else 0)')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr

import xml.etree.ElementTree as ET

import numpy as np
from poses import random_pose
import pytest

from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.model.kinematics import GRAVITY
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.urdf import BASE_LINK
from exo_rmrctc.core.model.urdf import BASE_TO_PELVIS_RPY
from exo_rmrctc.core.model.urdf import LINK_NAMES
from exo_rmrctc.core.model.urdf import Ros2Control

PREFIXED = Ros2Control(prefix='left_', gear_ratios={'knee_flexion': 100.0})


def _floats(text):
    return np.array([float(v) for v in text.split()])


def _rot_rpy(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _urdf_fk(root, q):
    """Chain the URDF's joint origins and z-axis rotations, as a URDF consumer would: the
    poses in base_link of the revolute joints' child links."""
    poses = []
    pose = np.eye(4)
    i = 0
    for joint in root.findall('joint'):
        origin = joint.find('origin')
        t = np.eye(4)
        t[:3, :3] = _rot_rpy(*_floats(origin.get('rpy')))
        t[:3, 3] = _floats(origin.get('xyz'))
        rz = np.eye(4)
        if joint.get('type') == 'revolute':
            rz[:3, :3] = _rot_rpy(0, 0, q[i])
            i += 1
        pose = pose @ t @ rz
        if joint.get('type') == 'revolute':
            poses.append(pose)
    return poses


def _base_to_pelvis():
    t = np.eye(4)
    t[:3, :3] = _rot_rpy(*BASE_TO_PELVIS_RPY)
    return t


def test_urdf_parses_and_matches_the_model(tall_model, rng):
    root = ET.fromstring(tall_model.to_urdf())
    assert root.tag == 'robot'
    joints = [j for j in root.findall('joint') if j.get('type') != 'fixed']
    assert [j.get('name') for j in joints] == list(JOINT_NAMES)
    assert [j.find('child').get('link') for j in joints] == list(LINK_NAMES)
    lower, upper = position_limits()
    for i, joint in enumerate(joints):
        assert joint.get('type') == 'revolute'
        limit = joint.find('limit')
        assert float(limit.get('lower')) == pytest.approx(lower[i], rel=1e-11)
        assert float(limit.get('upper')) == pytest.approx(upper[i], rel=1e-11)
    links = {link.get('name'): link for link in root.findall('link')}
    for i, name in enumerate(LINK_NAMES):
        inertial = links[name].find('inertial')
        mass = float(inertial.find('mass').get('value'))
        assert mass == pytest.approx(tall_model.mass[i], rel=1e-11)
        np.testing.assert_allclose(_floats(inertial.find('origin').get('xyz')),
                                   tall_model.com[i], atol=1e-11)
        it = inertial.find('inertia')
        tensor = np.array([[it.get('ixx'), it.get('ixy'), it.get('ixz')],
                           [it.get('ixy'), it.get('iyy'), it.get('iyz')],
                           [it.get('ixz'), it.get('iyz'), it.get('izz')]], dtype=float)
        np.testing.assert_allclose(tensor, tall_model.inertia[i], atol=1e-13)
    for _ in range(10):
        q = random_pose(rng)
        frames = tall_model.forward_kinematics(q)
        for i, pose in enumerate(_urdf_fk(root, q)):
            np.testing.assert_allclose(pose, _base_to_pelvis() @ frames[i + 1], atol=1e-10)


def test_no_link_but_the_root_is_massless_and_the_leg_weighs_what_the_model_does(tall_model):
    # sdformat's URDF conversion drops a link without <inertial> or with a mass <= 0, with its
    # parent joint and the chain below it; MuJoCo refuses a moving body without mass. The
    # root, base_link, is lumped with the fixed pelvis, which has a mass of its own.
    root = ET.fromstring(tall_model.to_urdf())
    masses = {link.get('name'): link.find('inertial/mass') for link in root.findall('link')}
    assert masses.pop('base_link') is None
    assert all(m is not None and float(m.get('value')) > 0.0 for m in masses.values()), masses
    moving = sum(float(masses[name].get('value')) for name in LINK_NAMES)
    assert moving == pytest.approx(tall_model.total_mass(), rel=1e-11)
    for link in root.findall('link'):
        it = link.find('inertial/inertia')
        if it is not None:
            tensor = np.array([[it.get('ixx'), it.get('ixy'), it.get('ixz')],
                               [it.get('ixy'), it.get('iyy'), it.get('iyz')],
                               [it.get('ixz'), it.get('iyz'), it.get('izz')]], dtype=float)
            principal = np.linalg.eigvalsh(tensor)
            assert principal.min() > 0.0
            assert principal[0] + principal[1] >= principal[2]   # MuJoCo's triangle rule


def test_the_written_file_loads_in_stock_mujoco_with_the_cores_dynamics(tall_model, rng,
                                                                        tmp_path):
    """`mujoco.MjModel.from_xml_path` with MuJoCo's own defaults, nothing of the project's:
    the same M(q) and bias forces as the core (gravity is an option no URDF states)."""
    import mujoco
    path = tmp_path / 'leg.urdf'
    path.write_text(tall_model.to_urdf())
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nq == 7 and [m.joint(i).name for i in range(m.njnt)] == list(JOINT_NAMES)
    m.opt.gravity[:] = (0.0, 0.0, -GRAVITY)
    d = mujoco.MjData(m)
    full = np.zeros((7, 7))
    lower, upper = position_limits()
    for _ in range(200):
        q, qd = rng.uniform(lower, upper), rng.uniform(-4.0, 4.0, 7)
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, full)
        core = tall_model.mass_matrix(q)
        assert np.abs(full - core).max() <= 1e-8 * np.abs(core).max()
        bias = tall_model.coriolis(q, qd) + tall_model.gravity(q)
        assert np.abs(d.qfrc_bias - bias).max() <= 1e-8 * np.abs(bias).max()
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        gravity = tall_model.gravity(q)
        assert np.abs(d.qfrc_bias - gravity).max() <= 1e-8 * np.abs(gravity).max()


def test_urdf_is_z_up():
    """REP-103: at q = 0 (standing) the leg hangs along -z of base_link, the toes forward
    (+x), and the pelvis axes are x0 up, z0 forward, y0 medial (-y for a left leg)."""
    r = _base_to_pelvis()[:3, :3]
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(r @ [0, 0, 1], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(r @ [0, 1, 0], [0, -1, 0], atol=1e-15)
    model = LowerLimbModel(Subject.paper())
    poses = _urdf_fk(ET.fromstring(model.to_urdf()), np.zeros(7))
    sole = poses[-1][:3, 3]
    leg = model.subject.thigh.length + model.subject.shank.length + model.subject.ankle_height
    np.testing.assert_allclose(sole, [0, 0, -leg], atol=1e-10)
    toes = poses[-1][:3, :3] @ [0, 0, 1]         # the foot's long axis z7
    np.testing.assert_allclose(toes, [1, 0, 0], atol=1e-10)


def test_every_segment_has_viewer_geometry(tall_model):
    root = ET.fromstring(tall_model.to_urdf())
    links = {link.get('name'): link for link in root.findall('link')}
    for name, shape in (('thigh', 'cylinder'), ('shank', 'cylinder'), ('foot', 'box'),
                        ('pelvis', 'sphere')):
        for kind in ('visual', 'collision'):
            assert links[name].find(f'{kind}/geometry/{shape}') is not None, (name, kind)
    cylinder = links['thigh'].find('visual/geometry/cylinder')
    assert float(cylinder.get('length')) == pytest.approx(tall_model.subject.thigh.length)


def test_pinocchio_with_standard_gravity_gives_the_model(paper_model, tall_model, rng):
    """An independent rigid-body library reads the URDF with gravity along -z (its default
    direction) and computes the model's M, V and G."""
    import pinocchio as pin
    for model in (paper_model, tall_model):
        robot = pin.buildModelFromXML(model.to_urdf())
        assert robot.nq == 7 and robot.nv == 7
        assert [robot.names[i] for i in range(1, robot.njoints)] == list(JOINT_NAMES)
        robot.gravity.linear = np.array([0.0, 0.0, -GRAVITY])
        data = robot.createData()
        for _ in range(5):
            q, qd = random_pose(rng), rng.uniform(-3.0, 3.0, 7)
            m = pin.crba(robot, data, q)
            m = np.triu(m) + np.triu(m, 1).T
            core = model.mass_matrix(q)
            assert np.abs(m - core).max() <= 1e-9 * np.abs(core).max()
            g = pin.computeGeneralizedGravity(robot, data, q)
            assert np.abs(g - model.gravity(q)).max() <= 1e-9 * np.abs(g).max()
            v = pin.nonLinearEffects(robot, data, q, qd) - g
            coriolis = model.coriolis(q, qd)
            assert np.abs(v - coriolis).max() <= 1e-9 * np.abs(coriolis).max()
        # the leg's total: every moving body of Pinocchio's model (the fixed pelvis is part of
        # its universe)
        moving = sum(robot.inertias[i].mass for i in range(1, robot.njoints))
        assert moving == pytest.approx(model.total_mass(), rel=1e-11)


def test_urdf_loads_in_yourdfpy(paper_model, tmp_path):
    import yourdfpy
    path = tmp_path / 'leg.urdf'
    path.write_text(paper_model.to_urdf())
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=True)
    assert robot.validate()
    assert list(robot.actuated_joint_names) == list(JOINT_NAMES)
    assert robot.base_link == 'base_link'
    robot.update_cfg(np.zeros(7))
    sole = robot.get_transform('foot', 'base_link')[:3, 3]
    leg = (paper_model.subject.thigh.length + paper_model.subject.shank.length
           + paper_model.subject.ankle_height)
    np.testing.assert_allclose(sole, [0, 0, -leg], atol=1e-9)
    assert len(robot.scene.geometry) >= 4      # the pelvis, thigh, shank and foot shapes


def _tree(root):
    """The URDF's links from its one root down (urdfdom's initTree and initRoot: every
    joint's parent and child links exist, no link is the child of two joints, one root)."""
    links = [link.get('name') for link in root.findall('link')]
    joints = root.findall('joint')
    assert len(set(links)) == len(links)
    assert len({j.get('name') for j in joints}) == len(joints)
    parent = {}
    for joint in joints:
        above, below = joint.find('parent').get('link'), joint.find('child').get('link')
        assert above in links and below in links, joint.get('name')
        assert below not in parent, f'{below} has two parents'
        parent[below] = above
    (base,) = [name for name in links if name not in parent]
    order, todo = [], [base]
    while todo:
        order.append(todo.pop())
        todo += [child for child, above in parent.items() if above == order[-1]]
    assert sorted(order) == sorted(links), 'links not reached from the root'
    return order


@pytest.mark.parametrize('prefix', ['', 'left_', 'exo2_'])
def test_a_prefix_renames_every_link_joint_and_material_and_keeps_the_tree(paper_model, prefix):
    root = ET.fromstring(paper_model.to_urdf(ros2_control=Ros2Control(prefix=prefix)))
    assert _tree(root) == [prefix + name for name in (BASE_LINK, 'pelvis', *LINK_NAMES)]
    joints = [j.get('name') for j in root.findall('joint')]
    assert joints == [prefix + name for name in ('base_to_pelvis', *JOINT_NAMES)]
    materials = [m.get('name') for m in root.iter('material')]
    assert materials and all(name.startswith(prefix) for name in materials)
    block = [j.get('name') for j in root.findall('ros2_control/joint')]
    assert block == joints[1:]


def test_the_prefixed_file_loads_in_mujoco_and_pinocchio_with_the_cores_dynamics(
        tall_model, rng, tmp_path):
    import mujoco
    import pinocchio as pin
    text = tall_model.to_urdf(ros2_control=PREFIXED)
    names = [f'left_{name}' for name in JOINT_NAMES]
    path = tmp_path / 'leg.urdf'
    path.write_text(text)
    m = mujoco.MjModel.from_xml_path(str(path))
    assert [m.joint(i).name for i in range(m.njnt)] == names
    d, full = mujoco.MjData(m), np.zeros((7, 7))
    robot = pin.buildModelFromXML(text)
    assert [robot.names[i] for i in range(1, robot.njoints)] == names
    data = robot.createData()
    for _ in range(5):
        q = random_pose(rng)
        core = tall_model.mass_matrix(q)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, full)
        assert np.abs(full - core).max() <= 1e-8 * np.abs(core).max()
        upper = pin.crba(robot, data, q)
        assert np.abs(np.triu(upper) + np.triu(upper, 1).T - core).max() <= \
            1e-9 * np.abs(core).max()

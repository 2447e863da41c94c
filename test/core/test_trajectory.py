import numpy as np
import pytest

from exo_rmrctc.core.model.kinematics import anatomical_sign
from exo_rmrctc.core.trajectory import load_csv
from exo_rmrctc.core.trajectory import MinimumJerk
from exo_rmrctc.core.trajectory import scenario
from exo_rmrctc.core.trajectory import Spline

AMP = np.radians([30, 60, 30, 60, 20, 20, 20]) * anatomical_sign()


def _check_derivatives(traj, t, tol):
    h = 1e-5
    q, qd, qdd = traj.sample(t)
    qp, qdp, _ = traj.sample(t + h)
    qm, qdm, _ = traj.sample(t - h)
    np.testing.assert_allclose(qd, (qp - qm) / (2 * h), atol=tol)
    np.testing.assert_allclose(qdd, (qdp - qdm) / (2 * h), atol=tol * 10)


def test_sequential_timing_and_peaks():
    traj = scenario('sequential')
    assert traj.duration == pytest.approx(28.0)
    for j in range(7):
        q, _, _ = traj.sample_at(4.0 * j + 2.0)    # mid-cycle of joint j: the peak
        assert q[j] == pytest.approx(AMP[j])
        assert np.count_nonzero(np.abs(q) > 1e-12) == 1
    q, qd, qdd = traj.sample(np.array([0.0, 28.0]))
    np.testing.assert_allclose(q, 0.0, atol=1e-12)
    np.testing.assert_allclose(qd, 0.0, atol=1e-12)


def test_simultaneous_two_cycles():
    traj = scenario('simultaneous')
    assert traj.duration == pytest.approx(8.0)
    for t in (2.0, 6.0):
        np.testing.assert_allclose(traj.sample_at(t)[0], AMP)
    np.testing.assert_allclose(traj.sample_at(4.0)[0], 0.0, atol=1e-12)


@pytest.mark.parametrize('name', ['sequential', 'simultaneous'])
def test_raised_cosine_derivatives_are_exact(name, rng):
    traj = scenario(name)
    t = rng.uniform(0.01, traj.duration - 0.01, 200)
    t = t[np.abs((t % 4.0) - 0.0) > 1e-3]           # away from the joints' start/stop instants
    _check_derivatives(traj, t, 1e-6)


def test_minimum_jerk_boundary_conditions(rng):
    q0, q1 = np.zeros(7), rng.uniform(-0.3, 0.3, 7)
    traj = MinimumJerk(q0, q1, 2.0, start=0.5)
    for t, q_expected in ((0.0, q0), (0.5, q0), (2.5, q1), (3.0, q1)):
        q, qd, qdd = traj.sample_at(t)
        np.testing.assert_allclose(q, q_expected, atol=1e-12)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-9)
    _check_derivatives(traj, rng.uniform(0.6, 2.4, 50), 1e-6)


def test_spline_interpolates_and_is_smooth(rng):
    t = np.linspace(0, 4, 41)
    y = 0.3 * np.sin(np.outer(t, np.arange(1, 8)) * 0.5)
    spline = Spline(t, y)
    np.testing.assert_allclose(spline.sample(t)[0], y, atol=1e-12)
    _check_derivatives(spline, rng.uniform(0.05, 3.95, 50), 1e-5)
    tm = np.linspace(0.5, 3.5, 77)      # away from the natural end conditions (qdd = 0)
    np.testing.assert_allclose(spline.sample(tm)[0], 0.3 * np.sin(np.outer(tm, np.arange(1, 8))
                                                                 * 0.5), atol=5e-4)


def test_csv_round_trip_and_rejections(tmp_path):
    t = np.linspace(0, 2, 21)
    q = np.zeros((21, 7))
    q[:, 1] = 0.5 * np.sin(np.pi * t / 2) ** 2
    path = tmp_path / 'traj.csv'
    np.savetxt(path, np.column_stack([t, q]), delimiter=',', header='t,' + ','.join(
        f'q{i}' for i in range(1, 8)), comments='')
    traj = load_csv(path)
    np.testing.assert_allclose(traj.sample(t)[0][:, 1], q[:, 1], atol=1e-12)
    q[10, 1] = 2.5          # hip_flexion 143 deg at t = 1 s: beyond the 120 deg range
    np.savetxt(path, np.column_stack([t, q]), delimiter=',', header='h', comments='')
    with pytest.raises(ValueError, match=r'hip_flexion at t = 0\.9\d\d s is 12\d\.\d\d deg'):
        load_csv(path)
    path.write_text('t,a\n0,1\n1,2\n')
    with pytest.raises(ValueError, match='columns'):
        load_csv(path)


def test_out_of_range_amplitude_rejected_naming_joint_time_value():
    # the first sample past 20 deg of the 30 deg excursion (joint 6 moves over 20-24 s)
    with pytest.raises(ValueError, match=r'ankle_dorsiflexion at t = 21\.217 s is 20\.01 deg'):
        scenario('sequential', amplitude_deg=[30, 60, 30, 60, 20, 30, 20])
    with pytest.raises(ValueError, match='scenario'):
        scenario('zigzag')


@pytest.mark.parametrize('name', ['sequential', 'simultaneous'])
def test_raised_cosine_sample_at_is_sample_bit_for_bit(name, rng):
    """The publisher's one-time path must give what the offline simulator's array path
    gives, to the last bit, also at the window edges (lockstep equals offline)."""
    traj = scenario(name)
    edges = np.concatenate([traj.start, traj.start + traj.cycles * traj.period])
    times = np.concatenate([edges, np.nextafter(edges, -np.inf), [-1.0, traj.duration + 1.0],
                            rng.uniform(0.0, traj.duration, 200)])
    q, qd, qdd = traj.sample(times)
    for k, t in enumerate(times):
        one = traj.sample_at(t)
        for name_, whole, got in zip(('q', 'qd', 'qdd'), (q, qd, qdd), one):
            assert np.array_equal(whole[k], got), (name_, t)


@pytest.mark.parametrize('text, message', [
    ('0,0,0,0,0,0,0,0\n1,0,0,0,0,0,0,0\n2,0,0,0,0,0,0,0\n', 'line 1 must be a header'),
    ('t' + ',q' * 7 + '\n0' + ',0' * 7 + '\n', 'at least 2 rows'),
    ('t' + ',q' * 7 + '\n0' + ',0' * 7 + '\n1' + ',0' * 6 + '\n', 'line 3 has 7 columns'),
    ('t' + ',q' * 7 + '\n0' + ',0' * 7 + '\n1,x' + ',0' * 6 + '\n',
     'non-numeric value on line 3'),
    ('t' + ',q' * 7 + '\n0' + ',0' * 7 + '\n1,nan' + ',0' * 6 + '\n',
     'non-finite value on line 3'),
    ('t' + ',q' * 7 + '\n0' + ',0' * 7 + '\n1' + ',0' * 7 + '\n1' + ',0' * 7 + '\n',
     r'time must increase from row to row \(line 4: 1 s\)'),
])
def test_a_bad_csv_is_named_with_its_line(tmp_path, text, message):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_csv(path)

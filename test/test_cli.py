import pathlib
import xml.etree.ElementTree as ET

from exo_rmrctc.cli import main

CONFIG = pathlib.Path(__file__).resolve().parents[1] / 'config'


def test_model_prints_segment_table(capsys):
    assert main(['model', '--weight-lb', '180', '--height-in', '70']) == 0
    out = capsys.readouterr().out
    for word in ('thigh', 'shank', 'foot', 'hip_flexion', 'M(0) eigenvalues'):
        assert word in out


def test_model_rejects_absurd_input(capsys):
    assert main(['model', '--weight-lb', '-3', '--height-in', '70']) == 2
    assert capsys.readouterr().err == ('error: --weight-lb must be in [40, 500] lb '
                                       '(--weight-lb: -3)\n')


def test_urdf_written_to_file(tmp_path):
    path = tmp_path / 'leg.urdf'
    assert main(['urdf', '--paper', '-o', str(path)]) == 0
    assert ET.parse(path).getroot().get('name') == 'exo_rmrctc_leg'


def test_gains_flags_the_paper_gains(capsys):
    assert main(['gains', str(CONFIG / 'paper_table5.yaml'), '--check']) == 1
    out = capsys.readouterr().out
    assert out.count('UNSTABLE') >= 14
    assert main(['gains', '--check', '--poles']) == 0
    out = capsys.readouterr().out
    assert 'UNSTABLE' not in out and 'loop 2 J_min:' in out


def test_simulate_a_csv_trajectory(tmp_path):
    import json

    import numpy as np
    t = np.linspace(0, 1, 11)
    q = np.zeros((11, 7))
    q[:, 1] = 0.2 * t
    path = tmp_path / 'move.csv'
    np.savetxt(path, np.column_stack([t, q]), delimiter=',', header='t,q1,q2,q3,q4,q5,q6,q7',
               comments='')
    out = tmp_path / 'sim'
    assert main(['simulate', '--scenario', 'csv', '--csv-path', str(path), '--out', str(out),
                 '--no-figures']) == 0
    data = json.loads((out / 'summary.json').read_text())
    assert data['scenario'] == 'csv' and data['duration_s'] == 1.0


def test_simulate_takes_every_condition_flag(tmp_path):
    # the condition flags are the stable interface scripts use; each lands in the run's meta
    import json
    out = tmp_path / 'sim'
    assert main(['simulate', '--scenario', 'simultaneous', '--duration', '0.2', '--out',
                 str(out), '--no-figures', '--conditions', 'ideal', '--plant-weight-lb', '190',
                 '--plant-height-in', '72', '--payload-kg', '2', '--friction-scale', '1.5',
                 '--omega-brk', '0.05', '--omega-brk-scale', '0.5', '--delay-periods', '2',
                 '--encoder-bits', '16', '--velocity-filter-hz', '150']) == 0
    meta = json.loads((out / 'summary.json').read_text())['meta']
    assert meta['plant_subject'].startswith('190 lb, 72 in') and '2 kg' in meta['plant_subject']
    assert meta['plant_friction_scale'] == 1.5 and meta['friction_omega_brk'] == 0.05
    assert meta['plant_friction_omega_brk'] == 0.025
    assert meta['delay_periods'] == 2 and meta['encoder_bits'] == 16
    assert meta['velocity_filter_hz'] == 150.0
    # the default is the realistic set
    assert main(['simulate', '--scenario', 'simultaneous', '--duration', '0.2', '--out',
                 str(out), '--no-figures']) == 0
    meta = json.loads((out / 'summary.json').read_text())['meta']
    assert meta['config_source'].endswith('realistic.yaml') and meta['delay_periods'] == 1
    assert meta['controller'] == 'rmrctc-observer'
    # files layer on top of the condition set, a later one winning; a controller by name
    assert main(['simulate', '--scenario', 'simultaneous', '--duration', '0.2', '--out',
                 str(out), '--no-figures', '--conditions', 'realistic', '--config',
                 str(CONFIG / 'realtime.yaml'), '--controller', 'rmrctc']) == 0
    meta = json.loads((out / 'summary.json').read_text())['meta']
    assert meta['config_source'].endswith(f'realistic.yaml + {CONFIG / "realtime.yaml"}')
    assert meta['controller'] == 'rmrctc'


def test_gains_check_lists_unstable_poses_of_the_range_of_motion(capsys):
    # the shipped ideal gains (designed for the protocol's poses, no delay) are unstable
    # somewhere in the range of motion once a command is one period late
    assert main(['gains', '--conditions', 'ideal', '--delay', '1', '--check']) == 1
    out = capsys.readouterr().out
    assert 'unstable cases' in out and 'UNSTABLE' in out
    for controller in ('rmrctc', 'rmrctc-weighted'):  # the realistic set's gains hold
        assert main(['gains', '--controller', controller, '--check']) == 0

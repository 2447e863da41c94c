import xml.etree.ElementTree as ET

from exo_rmrctc.cli import main


def test_model_prints_segment_table(capsys):
    assert main(['model', '--weight-lb', '180', '--height-in', '70']) == 0
    out = capsys.readouterr().out
    for word in ('thigh', 'shank', 'foot', 'hip_flexion', 'M(0) eigenvalues'):
        assert word in out


def test_model_rejects_absurd_input(capsys):
    assert main(['model', '--weight-lb', '-3', '--height-in', '70']) == 2
    assert 'weight_lb' in capsys.readouterr().err


def test_urdf_written_to_file(tmp_path):
    path = tmp_path / 'leg.urdf'
    assert main(['urdf', '--paper', '-o', str(path)]) == 0
    assert ET.parse(path).getroot().get('name') == 'exo_rmrctc_leg'

import math

import pytest

from exo_rmrctc.core.model.anthropometry import body_and_segment_densities
from exo_rmrctc.core.model.anthropometry import IN_TO_M
from exo_rmrctc.core.model.anthropometry import LB_TO_KG
from exo_rmrctc.core.model.anthropometry import segment_inertia_from_radii
from exo_rmrctc.core.model.anthropometry import Subject

# Table 5, units corrected: lengths (in), masses (lb), inertias (kg m^2, long/ml/other).
TABLE5_LENGTH_IN = {'thigh': 16.14, 'shank': 18.89, 'foot': 10.23}
TABLE5_MASS_LB = {'thigh': 12.45, 'shank': 7.67, 'foot': 2.05}


def test_body_density_is_a_specific_gravity():
    # docs/model.md, errata: Eq 1 for 67 in, 163 lb gives 1.055 (g/cm^3, not lb/ft^3).
    assert body_and_segment_densities(163, 67)['body'] == pytest.approx(1.0547, abs=5e-4)


@pytest.mark.parametrize('weight', [150, 160, 170, 180, 190, 200])
@pytest.mark.parametrize('height', [50, 55, 60, 65, 70, 75])
def test_densities_are_physical_over_table6(weight, height):
    # Whole bodies range from about 0.90 (fat's density: short, heavy subjects) to 1.10 g/cm^3;
    # limb segments, with more muscle and bone, lie a little above the body.
    rho = body_and_segment_densities(weight, height)
    for name in ('body', 'thigh', 'shank', 'foot'):
        assert 0.90 < rho[name] < 1.2, (name, rho[name])
    for name in ('thigh', 'shank', 'foot'):
        assert rho[name] > rho['body'] - 0.01, name


def test_weight_height_lengths_match_table5_within_2_percent():
    s = Subject.from_weight_height(weight_lb=163, height_in=67)
    for name, length_in in TABLE5_LENGTH_IN.items():
        assert getattr(s, name).length == pytest.approx(length_in * IN_TO_M, rel=0.02)


def test_eqs_19_21_reproduce_table5_inertias_within_5_percent():
    paper = Subject.paper()
    for name in ('thigh', 'shank', 'foot'):
        seg = getattr(paper, name)
        computed = segment_inertia_from_radii(name, seg.mass, seg.length)
        for got, table in zip(computed, seg.inertia):
            assert got == pytest.approx(table, rel=0.05), name


def test_mass_difference_from_table5_is_the_documented_one():
    # docs/model.md: the corrected Eqs 2-11 give thigh +23.5 %, shank +4.7 %, foot +5.2 %.
    s = Subject.from_weight_height(weight_lb=163, height_in=67)
    expected = {'thigh': 0.235, 'shank': 0.047, 'foot': 0.052}
    for name, excess in expected.items():
        ratio = getattr(s, name).mass / (TABLE5_MASS_LB[name] * LB_TO_KG) - 1.0
        assert ratio == pytest.approx(excess, abs=0.005), name


def test_segment_mass_sum_is_a_plausible_fraction_of_body_mass():
    s = Subject.from_weight_height(weight_lb=163, height_in=67)
    leg = s.thigh.mass + s.shank.mass + s.foot.mass
    assert 0.14 < leg / s.weight_kg < 0.18   # about 16 % of body mass per leg


def test_paper_subject_units_corrected():
    p = Subject.paper()
    assert p.thigh.com == pytest.approx(0.170, abs=1e-3)      # "170 cm" is 17.0 cm
    assert p.shank.length == pytest.approx(0.4798, abs=1e-4)  # "48.79 cm" is 47.98 cm
    assert p.foot.length == pytest.approx(0.2598, abs=1e-4)   # "25.88 cm" is 25.98 cm
    assert p.thigh.mass == pytest.approx(5.647, abs=1e-3)


@pytest.mark.parametrize('weight, height, field', [
    (float('nan'), 67, 'weight_lb'), (163, float('inf'), 'height_in'), (0, 67, 'weight_lb'),
    (-5, 67, 'weight_lb'), (163, 2, 'height_in'), (5000, 67, 'weight_lb'),
    ('heavy', 67, 'weight_lb')])
def test_bad_inputs_are_rejected_with_the_value(weight, height, field):
    with pytest.raises(ValueError) as err:
        Subject.from_weight_height(weight_lb=weight, height_in=height)
    assert field in str(err.value)
    assert str(weight if field == 'weight_lb' else height) in str(err.value)


def test_payload_adds_mass_at_the_foot_only():
    p = Subject.paper()
    loaded = p.with_payload(2.0)
    assert loaded.foot.mass == pytest.approx(p.foot.mass + 2.0)
    assert loaded.thigh == p.thigh and loaded.foot.com == p.foot.com
    with pytest.raises(ValueError, match='payload_kg'):
        p.with_payload(-1)
    assert math.isclose(p.with_payload(0).foot.mass, p.foot.mass)

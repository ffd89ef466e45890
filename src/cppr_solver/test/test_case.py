import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from cppr_solver.case import CaseError, case_from_dict, load_case

CONFIG = Path(__file__).resolve().parents[3] / 'config' / 'cppr'


def two_tubes():
    tube = {'name': 'a', 'outer_radius': 1.25e-3, 'inner_radius': 1.18e-3,
            'patterned_length': 0.03, 'offset': -1.0e-3, 'EI_x': 1e-3, 'EI_y': 1e-4,
            'GJ': 1e-4}
    inner = dict(tube, name='b', outer_radius=1.0e-3, inner_radius=0.9e-3,
                 patterned_length=0.035, offset=0.8e-3)
    return {'name': 't', 'tubes': [tube, inner]}


def test_paper_case_files_load_with_si_values():
    case1 = load_case(CONFIG / 'case1.yaml')
    seg = case1.segments[0]
    assert seg.length == 0.030 and seg.tip_length == 0.003
    assert seg.tubes[0].offset(0.01) == -1.09e-3 and seg.tubes[1].offset(0.01) == 0.94e-3
    assert seg.tubes[0].ei_y(0.0) == pytest.approx(1.25e-4)      # 1.25 N cm^2
    assert seg.pattern_start(1) == pytest.approx(-0.0075)
    assert seg.tubes[0].slots.overlap_angle == pytest.approx(math.radians(120))
    case3 = load_case(CONFIG / 'case3.yaml')
    assert case3.n_actuations == 3
    assert [t.alpha for t in case3.segments[0].tubes] == pytest.approx(
        [0.0, math.radians(120), math.radians(240)])
    assert case3.segments[0].tubes[2].ei_y(0.0) == pytest.approx(1.89e-4)  # N cm^2 read
    case2 = load_case(CONFIG / 'case2.yaml')
    assert not case2.segments[0].tubes[0].offset.is_constant


def test_exponent_without_dot_or_sign_reads_as_float(tmp_path):
    data = two_tubes()
    data['tubes'][0]['EI_x'] = 'EXPONENT'
    text = yaml.safe_dump(data).replace('EXPONENT', '2e-3')
    assert 'EI_x: 2e-3' in text
    assert yaml.safe_load(text)['tubes'][0]['EI_x'] == '2e-3'   # plain YAML 1.1: a string
    path = tmp_path / 'c.yaml'
    path.write_text(text)
    assert load_case(path).segments[0].tubes[0].ei_x(0.0) == 2e-3


@pytest.mark.parametrize('mutate, message', [
    (lambda d: d.pop('name'), r"missing required key\(s\) \['name'\]"),
    (lambda d: d.update(colour=1), r"unknown key\(s\) \['colour'\]"),
    (lambda d: d['tubes'][0].pop('GJ'), r"tubes\[0\]: missing required key\(s\) \['GJ'\]"),
    (lambda d: d['tubes'][0].update(inner_radius=2e-3), r"'a'\)\.inner_radius: must be <"),
    (lambda d: d['tubes'][1].update(outer_radius=1.2e-3), r"tubes\[1\] \('b'\)\.outer_radius"),
    (lambda d: d['tubes'][1].update(offset={'linear': {'s': [0, 0.03], 'values': [-1e-4, 1e-4]}}),
     r"'b'\)\.offset: must not be zero or change sign"),
    (lambda d: d['tubes'][0].update(offset=2e-3), r"'a'\)\.offset: \|x_i\| must stay below"),
    (lambda d: d['tubes'][1].update(EI_y={'polynomial': [1e-4, -1e-2]}),
     r"'b'\)\.EI_y: must be > 0 over the pattern"),
    (lambda d: d['tubes'][0].update(alpha=0.0, alpha_deg=0.0), 'give alpha .* not both'),
    (lambda d: d.update(polynomial_order=2.5), 'polynomial_order: expected an integer'),
    (lambda d: d.update(load_point='tip'), 'load_point: must be one of'),
    (lambda d: d.update(segments=[]), 'give either tubes .* or segments'),
    (lambda d: d['tubes'].pop(), 'at least 2 tubes'),
    (lambda d: d.update(strain_limit=0.5), r'strain_limit: must be in \(0, 0.2\)'),
])
def test_invalid_cases_name_the_field(mutate, message):
    data = two_tubes()
    mutate(data)
    with pytest.raises(CaseError, match=message):
        case_from_dict(copy.deepcopy(data), 'bad.yaml')


def test_file_errors_name_the_file_and_line(tmp_path):
    with pytest.raises(CaseError, match="missing.yaml: case file .* does not exist"):
        load_case(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\ntubes: [\n  - a\n')
    with pytest.raises(CaseError, match=r'bad.yaml: invalid YAML at line \d+'):
        load_case(bad)


def test_actuation_checks():
    case = case_from_dict(two_tubes())
    np.testing.assert_array_equal(case.check_actuation([0.0, 1e-3]), [0.0, 1e-3])
    with pytest.raises(CaseError, match='q: expected 2 actuation values'):
        case.check_actuation([0.0])
    with pytest.raises(CaseError, match='q: values must be finite'):
        case.check_actuation([0.0, float('nan')])
    # Tube b's pattern starts 5 mm before the bending section: pushing 6 mm brings uncut
    # (x = 0) material into it.
    with pytest.raises(CaseError, match=r"q\[1\]: tube 'b' pushed too far"):
        case.check_actuation([0.0, -6e-3])
    with pytest.raises(CaseError, match=r"q\[1\]: tube 'b' pulled too far"):
        case.check_actuation([0.0, 16e-3])


def test_case2_file_is_what_the_documented_derivation_gives():
    """case2.yaml holds the output of cppr_solver.paper.case2_profiles() (Fig. 16 stand-in)."""
    from cppr_solver.paper import case2_profiles

    tubes = load_case(CONFIG / 'case2.yaml').segments[0].tubes
    derived = case2_profiles()
    s = np.linspace(-0.005, 0.030, 8)
    for tube, values in zip(tubes, derived):
        for key, prof in (('offset', tube.offset), ('EI_x', tube.ei_x), ('EI_y', tube.ei_y),
                          ('GJ', tube.gj)):
            np.testing.assert_allclose(prof(s), np.polynomial.polynomial.polyval(
                s, values[key]), rtol=1e-8)
        assert min(values['r2'].values()) > 0.99
    # Converging offsets (eq. 40: 80 -> 120 deg): |x| shrinks towards the tip.
    assert abs(tubes[0].offset(0.03)) < abs(tubes[0].offset(0.0))

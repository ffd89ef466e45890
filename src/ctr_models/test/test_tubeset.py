"""Tests of tube-set loading and validation."""
import copy
import math
from pathlib import Path

import pytest
import yaml

from ctr_models.tubeset import Section, Tube, TubeSet, TubeSetError, load_tubeset

SEED002 = Path(__file__).resolve().parents[3] / 'config' / 'tubesets' / 'seed002_three_tube.yaml'


def base_data():
    return {
        'name': 'test',
        'tubes': [
            {'name': 'outer', 'outer_diameter': 2.0e-3, 'inner_diameter': 1.8e-3,
             'youngs_modulus': 60e9, 'poissons_ratio': 0.3,
             'sections': [{'length': 0.1, 'precurvature': [0.0, 0.0]},
                          {'length': 0.05, 'precurvature': [0.0, 5.0]}]},
            {'name': 'middle', 'outer_diameter': 1.7e-3, 'inner_diameter': 1.4e-3,
             'youngs_modulus': 60e9, 'shear_modulus': 21e9,
             'sections': [{'length': 0.2, 'precurvature': [1.0, 2.0]}]},
            {'name': 'inner', 'bending_stiffness': 0.01, 'torsional_stiffness': 0.007,
             'outer_diameter': 1.2e-3,
             'sections': [{'length': 0.3, 'precurvature': [0.0, 15.0]}]},
        ],
    }


def test_seed002_file_has_table_i_values():
    tubes = load_tubeset(SEED002)
    assert [t.name for t in tubes.tubes] == ['tube1', 'tube2', 'tube3']
    ei = tubes.bending_stiffnesses()
    assert ei[0] == ei[1]
    assert ei[2] / ei[0] == pytest.approx(0.286, rel=1e-12)        # Table I relative stiffness
    gj = tubes.torsional_stiffnesses()
    assert gj[2] / gj[0] == pytest.approx(0.286, rel=1e-12)
    # Curved lengths and curvatures of Table I (after each tube's transmission section)
    assert tubes.tubes[0].sections[-1] == Section(0.150, (0.0, 4.348))
    assert tubes.tubes[1].sections[-1] == Section(0.150, (0.0, 4.348))
    assert tubes.tubes[2].sections[-2:] == (Section(0.150, (0.0, 0.0)),
                                            Section(0.08639, (0.0, 18.182)))
    for tube in tubes.tubes:                                          # straight transmissions
        assert tube.sections[0].precurvature == (0.0, 0.0)


def test_material_form_gives_ei_and_gj():
    tubes = TubeSet.from_dict(base_data())
    outer, middle, inner = tubes.tubes
    area = math.pi * (2.0e-3 ** 4 - 1.8e-3 ** 4) / 64
    assert outer.bending_stiffness == pytest.approx(60e9 * area, rel=1e-14)
    assert outer.torsional_stiffness == pytest.approx(60e9 / 2.6 * 2 * area, rel=1e-14)
    area = math.pi * (1.7e-3 ** 4 - 1.4e-3 ** 4) / 64
    assert middle.torsional_stiffness == pytest.approx(21e9 * 2 * area, rel=1e-14)
    assert inner.bending_stiffness == 0.01 and inner.inner_diameter is None
    assert outer.length == pytest.approx(0.15)
    assert list(outer.section_ends()) == pytest.approx([0.1, 0.15])


def test_content_hash_is_stable_and_tracks_physical_content():
    tubes = TubeSet.from_dict(base_data())
    renamed = base_data()
    renamed['name'] = 'other'
    renamed['tubes'][0]['name'] = 'renamed'
    assert TubeSet.from_dict(renamed).content_hash() == tubes.content_hash()
    assert TubeSet.from_dict(tubes.to_dict()).content_hash() == tubes.content_hash()
    changed = base_data()
    changed['tubes'][2]['sections'][0]['length'] = 0.3000001
    assert TubeSet.from_dict(changed).content_hash() != tubes.content_hash()
    assert len(tubes.content_hash()) == 64
    int(tubes.content_hash(), 16)


def mutate(path, value):
    data = base_data()
    target = data
    for key in path[:-1]:
        target = target[key]
    if value is DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return data


DELETE = object()


@pytest.mark.parametrize('path, value, message', [
    (('tubes', 2, 'sections', 0, 'length'), -0.01,
     "tube 'inner' (tubes[2]).sections[0].length: must be > 0, got -0.01"),
    (('tubes', 0, 'sections', 1, 'length'), 0.0,
     "tube 'outer' (tubes[0]).sections[1].length: must be > 0, got 0.0"),
    (('tubes', 0, 'inner_diameter'), 2.0e-3,
     "tube 'outer' (tubes[0]).inner_diameter: must be < outer_diameter"),
    (('tubes', 1, 'outer_diameter'), 1.9e-3,
     "tube 'middle' (tubes[1]).outer_diameter: 0.0019 does not fit inside tube 'outer' "
     "(tubes[0]) of inner_diameter 0.0018"),
    (('tubes', 2, 'outer_diameter'), 1.5e-3,
     "tube 'inner' (tubes[2]).outer_diameter: 0.0015 does not fit inside tube 'middle'"),
    (('tubes', 1, 'sections', 0, 'precurvature'), [1.0, float('nan')],
     "tube 'middle' (tubes[1]).sections[0].precurvature[1]: must be finite"),
    (('tubes', 2, 'bending_stiffness'), float('inf'),
     "tube 'inner' (tubes[2]).bending_stiffness: must be finite"),
    (('tubes', 0, 'youngs_modulus'), 'sixty',
     "tube 'outer' (tubes[0]).youngs_modulus: must be a number, got 'sixty'"),
    (('tubes', 0, 'colour'), 'blue', "tube 'outer' (tubes[0]).colour: unknown key"),
    (('tubes', 0, 'sections', 0, 'radius'), 0.2,
     "tube 'outer' (tubes[0]).sections[0].radius: unknown key"),
    (('units',), 'mm', 'tube set.units: unknown key'),
    (('tubes', 1, 'sections'), DELETE, "tube 'middle' (tubes[1]).sections: missing required"),
    (('tubes', 1, 'name'), DELETE, 'tubes[1].name: missing required field'),
    (('tubes', 0, 'sections', 0, 'precurvature'), DELETE,
     "tube 'outer' (tubes[0]).sections[0].precurvature: missing required field"),
    (('tubes', 2, 'torsional_stiffness'), DELETE,
     "tube 'inner' (tubes[2]).torsional_stiffness: missing required field"),
    (('tubes', 1, 'bending_stiffness'), 0.01,
     "tube 'middle' (tubes[1]).shear_modulus: give either bending_stiffness"),
    (('tubes', 0, 'outer_diameter'), DELETE,
     "tube 'outer' (tubes[0]).outer_diameter: required with youngs_modulus"),
    (('tubes', 0, 'poissons_ratio'), 0.7,
     "tube 'outer' (tubes[0]).poissons_ratio: must be in (-1, 0.5]"),
    (('tubes', 0, 'sections', 1, 'precurvature'), [1.0],
     "tube 'outer' (tubes[0]).sections[1].precurvature: must be a list [u_x, u_y]"),
    (('tubes', 0, 'sections'), [], "tube 'outer' (tubes[0]).sections: must be a non-empty"),
    (('tubes', 2, 'name'), 'outer', "tube 'outer' (tubes[2]).name: duplicate tube name"),
    (('tubes',), [], 'tubes: must be a non-empty list'),
    (('name',), DELETE, 'tube set.name: missing required field'),
])
def test_validation_errors_name_tube_and_field(path, value, message):
    with pytest.raises(TubeSetError) as error:
        TubeSet.from_dict(mutate(path, value), source='set.yaml')
    assert str(error.value).startswith('set.yaml: ' + message), str(error.value)


def test_invalid_data_changes_nothing_and_valid_data_still_loads():
    data = base_data()
    snapshot = copy.deepcopy(data)
    bad = mutate(('tubes', 0, 'sections', 0, 'length'), -1.0)
    with pytest.raises(TubeSetError):
        TubeSet.from_dict(bad)
    assert data == snapshot
    assert TubeSet.from_dict(data).n_tubes == 3


def test_load_tubeset_reports_file_problems(tmp_path):
    with pytest.raises(TubeSetError, match='cannot read tube-set file'):
        load_tubeset(tmp_path / 'missing.yaml')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('name: [unclosed\n')
    with pytest.raises(TubeSetError, match='not valid YAML'):
        load_tubeset(broken)
    listed = tmp_path / 'list.yaml'
    listed.write_text('- 1\n- 2\n')
    with pytest.raises(TubeSetError, match='tube set: must be a mapping'):
        load_tubeset(listed)
    good = tmp_path / 'good.yaml'
    good.write_text(yaml.safe_dump(base_data()))
    assert load_tubeset(good) == TubeSet.from_dict(base_data())


def test_direct_construction_validates_fields():
    with pytest.raises(TubeSetError, match='^length: must be > 0'):
        Section(-0.1, (0.0, 0.0))
    with pytest.raises(TubeSetError, match='^torsional_stiffness: must be > 0'):
        Tube('t', 0.01, 0.0, (Section(0.1, (0.0, 0.0)),))
    with pytest.raises(TubeSetError, match='^inner_diameter: must be < outer_diameter'):
        Tube('t', 0.01, 0.01, (Section(0.1, (0.0, 0.0)),), outer_diameter=1e-3,
             inner_diameter=1e-3)


def test_yaml_1_2_numbers_are_read_as_numbers(tmp_path):
    """``60.0e9`` and ``1.2e-3`` (YAML 1.2, ROS parameter files) are floats, not strings."""
    text = """name: yaml12
tubes:
  - name: outer
    outer_diameter: 2.0e-3
    inner_diameter: 1.8e-3
    youngs_modulus: 60.0e9
    poissons_ratio: 0.33
    sections:
      - {length: 1e-1, precurvature: [0, 5e0]}
  - name: inner
    outer_diameter: 1.6e-3
    inner_diameter: 1.2e-3
    youngs_modulus: 65e9
    shear_modulus: .25e11
    sections:
      - {length: 0.2, precurvature: [0.0, 1.2E+1]}
"""
    assert isinstance(yaml.safe_load(text)['tubes'][0]['youngs_modulus'], str)   # YAML 1.1
    path = tmp_path / 'yaml12.yaml'
    path.write_text(text)
    tubes = load_tubeset(path)
    outer, inner = tubes.tubes
    area = math.pi * (2.0e-3 ** 4 - 1.8e-3 ** 4) / 64
    assert outer.bending_stiffness == pytest.approx(60e9 * area, rel=1e-14)
    assert outer.sections[0] == Section(0.1, (0.0, 5.0))
    area = math.pi * (1.6e-3 ** 4 - 1.2e-3 ** 4) / 64
    assert inner.bending_stiffness == pytest.approx(65e9 * area, rel=1e-14)
    assert inner.torsional_stiffness == pytest.approx(0.25e11 * 2 * area, rel=1e-14)
    assert inner.sections[0].precurvature == (0.0, 12.0)
    # a quoted number stays a string and is refused, naming the field
    path.write_text(text.replace('youngs_modulus: 65e9', "youngs_modulus: '65e9'"))
    with pytest.raises(TubeSetError, match=r"tubes\[1\]\)\.youngs_modulus: must be a number"):
        load_tubeset(path)


def test_yaml_loader_keeps_other_scalars():
    from ctr_models.yaml_util import safe_load
    data = safe_load('a: 1\nb: 0x10\nc: 1e\nd: 1.0.0\ne: .inf\nf: true\ng: -3E+2\nh: 7.\n')
    assert data == {'a': 1, 'b': 16, 'c': '1e', 'd': '1.0.0', 'e': math.inf, 'f': True,
                    'g': -300.0, 'h': 7.0}
    assert isinstance(data['a'], int)

"""Tests of the kinematic calibration (ctr_models.calibration) and ``ctr-models calibrate``.

The simulated data use a 2 mm integration step and 80 configurations to keep the module
fast (about 10 s); the shipped calibrated file is checked at the 1 mm step it was made with.
"""
import json
from pathlib import Path
import re
import shlex

import numpy as np
import pytest

from ctr_models import calibration as cal
from ctr_models.calibration import CalibrationError
from ctr_models.cli import main
from ctr_models.results import SolverStatus
from ctr_models.tubeset import Section, Tube, TubeSet, load_tubeset

ROOT = Path(__file__).resolve().parents[3]
TUBESETS = ROOT / 'config' / 'tubesets'
NOMINAL_FILE = TUBESETS / 'seed002_three_tube.yaml'
TRUE_FILE = TUBESETS / 'seed002_three_tube_simulated_truth.yaml'
CALIBRATED_FILE = TUBESETS / 'seed002_three_tube_calibrated.yaml'
PARAMETERS = ('tube1.precurvature', 'tube2.precurvature', 'tube3.precurvature',
              'tube3.stiffness')
STEP = 2e-3
NOISE = 5e-4


@pytest.fixture(scope='module')
def nominal():
    return load_tubeset(NOMINAL_FILE)


@pytest.fixture(scope='module')
def truth():
    return load_tubeset(TRUE_FILE)


@pytest.fixture(scope='module')
def data(truth):
    return cal.simulate_measurements(truth, 80, noise=NOISE, seed=7, step=STEP)


@pytest.fixture(scope='module')
def result(nominal, data):
    return cal.calibrate(nominal, data.joints, data.tip_positions, PARAMETERS, step=STEP)


def test_the_truth_is_a_scaled_nominal(nominal, truth):
    """The simulated truth: tubes 1-2 precurvature x1.06, tube 3's x0.95, its stiffness x1.12."""
    expected = [4.609 / 4.348, 4.609 / 4.348, 17.273 / 18.182, 0.320 / 0.286]
    np.testing.assert_allclose(cal.scales_between(nominal, truth, PARAMETERS), expected,
                               rtol=1e-4)


def test_recovers_the_true_scales(nominal, truth, result):
    true = cal.scales_between(nominal, truth, PARAMETERS)
    assert result.success and result.status == SolverStatus.CONVERGED, result.message
    assert result.parameters == PARAMETERS
    error = result.scales - true
    # within a few standard errors, which are small: fitting nothing (scales 1) is 0.05-0.12
    # off, a sign error in the Jacobian does not converge to the truth
    assert np.all(np.abs(error) < 4.0 * result.standard_errors), (result.scales, true)
    assert np.all(result.standard_errors[:3] < 0.004) and result.standard_errors[3] < 0.025
    assert np.all(np.abs(error[:3]) < 0.01) and abs(error[3]) < 0.04
    # the residual falls to the tracker noise: sqrt(3) sigma for the 3-D distance
    assert result.rms_before > 2e-3
    assert np.sqrt(3) * NOISE * 0.85 < result.rms_after < np.sqrt(3) * NOISE * 1.15
    assert 0.85 * NOISE < result.sigma < 1.15 * NOISE
    assert result.condition_number < 100
    assert result.nit >= 2 and result.nfev >= result.nit and result.solves > 80 * result.nit
    assert np.allclose(np.diag(result.correlation), 1.0)
    summary = result.as_dict()
    assert summary['status'] == 'CONVERGED' and summary['samples'] == 80


def test_the_calibrated_tubes_predict_fresh_configurations(nominal, truth, result):
    fresh = cal.simulate_measurements(truth, 40, noise=0.0, seed=8, step=STEP)
    errors = {}
    for label, tubes in (('nominal', nominal), ('calibrated', result.calibrated_tubeset())):
        tips, ok = cal.model_tip_positions(tubes, fresh.joints, step=STEP)
        assert ok.all()
        errors[label] = np.linalg.norm(tips - fresh.true_tip_positions, axis=1)
    assert np.median(errors['nominal']) > 1e-3
    assert np.median(errors['calibrated']) < 0.15 * np.median(errors['nominal'])
    assert errors['calibrated'].max() < 0.3e-3


def test_the_calibrated_tube_set_and_its_yaml(nominal, result, tmp_path):
    calibrated = result.calibrated_tubeset()
    assert calibrated.name == 'seed002_three_tube_calibrated'
    np.testing.assert_allclose(cal.scales_between(nominal, calibrated, PARAMETERS),
                               result.scales, rtol=1e-12)
    path = result.write_tubeset(tmp_path / 'out.yaml', command='ctr-models calibrate ...',
                                data='test data', nominal_file='nominal.yaml')
    text = path.read_text()
    assert text.startswith('# Calibrated tube set: seed002_three_tube')
    assert '# Command: ctr-models calibrate ...' in text and '# Data: test data' in text
    for name, scale in zip(PARAMETERS, result.scales):
        assert f'#   {name}' in text and f'{scale:.5f} +-' in text
    loaded = load_tubeset(path)
    assert loaded.content_hash() == calibrated.content_hash()
    assert loaded.lengths().tolist() == nominal.lengths().tolist()


def _tube_set(curvature=(1.0, 2.0)):
    a = Tube('a', 0.04, 0.03, (Section(0.01, (0.0, 0.0)), Section(0.1, curvature)))
    b = Tube('b', 0.02, 0.015, (Section(0.02, (0.0, 0.0)), Section(0.05, (-3.0, 0.5)),
                                Section(0.05, (0.0, 4.0))))
    return TubeSet('two', (a, b))


def test_apply_scales_scales_both_precurvature_components_and_both_stiffnesses():
    tubes = _tube_set()
    scaled = cal.apply_scales(tubes, ['tube1.precurvature', 'tube2.section2.precurvature',
                                      'tube2.stiffness'], [1.1, 0.9, 1.2])
    assert scaled.tubes[0].sections[1].precurvature == pytest.approx((1.1, 2.2))
    assert scaled.tubes[1].sections[1].precurvature == pytest.approx((-2.7, 0.45))
    assert scaled.tubes[1].sections[2].precurvature == (0.0, 4.0)     # other section kept
    assert scaled.tubes[1].bending_stiffness == pytest.approx(0.024)
    assert scaled.tubes[1].torsional_stiffness == pytest.approx(0.018)
    assert scaled.tubes[0].bending_stiffness == 0.04                   # the reference
    whole = cal.apply_scales(tubes, 'tube2.precurvature', [2.0])
    assert [s.precurvature for s in whole.tubes[1].sections] == [(0.0, 0.0), (-6.0, 1.0),
                                                                 (0.0, 8.0)]
    back = cal.scales_between(tubes, scaled, ['tube1.precurvature',
                                              'tube2.section2.precurvature', 'tube2.stiffness'])
    np.testing.assert_allclose(back, [1.1, 0.9, 1.2])
    # tube 2 as a whole is not one multiple of the nominal
    assert np.isnan(cal.scales_between(tubes, scaled, 'tube2.precurvature')[0])
    with pytest.raises(CalibrationError) as info:
        cal.apply_scales(tubes, 'tube1.precurvature', [-1.0])
    assert info.value.field == 'scales'


@pytest.mark.parametrize('names, message', [
    ('tube4.precurvature', 'tubes 1 to 3'),
    ('tube1.curvature', 'unknown parameter'),
    ('tube0.stiffness', 'tubes 1 to 3'),
    ('tube3.section4.precurvature', 'sections 1 to 3'),
    ('tube3.section2.precurvature', 'no precurvature'),      # tube 3's straight section
    ('tube3.section3.stiffness', 'stiffness is per tube'),
    ('tube3.precurvature,tube3.section3.precurvature', 'overlaps'),
    ('tube1.precurvature,tube1.precurvature', 'selected twice'),
    ('tube1.stiffness,tube2.stiffness,tube3.stiffness', 'ratios'),
    ('', 'at least one'),
])
def test_parameter_names_are_checked(nominal, names, message):
    with pytest.raises(CalibrationError) as info:
        cal.parse_parameters(nominal, names)
    assert info.value.field == 'parameters' and message in str(info.value)


def test_all_parameters_leaves_tube1_stiffness_as_the_reference(nominal):
    assert cal.all_parameters(nominal) == ['tube1.precurvature', 'tube2.precurvature',
                                           'tube3.precurvature', 'tube2.stiffness',
                                           'tube3.stiffness']
    assert len(cal.parse_parameters(nominal, cal.all_parameters(nominal))) == 5


def _bad(data, **changes):
    args = {'joints': data.joints, 'tip_positions': data.tip_positions}
    args.update(changes)
    return args


def test_bad_input_is_refused_naming_the_field(nominal, data):
    nan_tips = data.tip_positions.copy()
    nan_tips[2, 1] = np.nan
    inf_joints = data.joints.copy()
    inf_joints[5, 3] = np.inf
    pushed = data.joints.copy()
    pushed[4, 4] = pushed[4, 3] + 0.2          # tube 3's carriage past the entry point
    cases = [
        (_bad(data, joints=data.joints[:, :4]), 'joints', 'shape'),
        (_bad(data, tip_positions=data.tip_positions[:-1]), 'tip_positions', 'rows'),
        (_bad(data, tip_positions=data.tip_positions[:, :2]), 'tip_positions', 'shape'),
        (_bad(data, tip_positions=nan_tips), 'tip_positions[2, 1]', 'finite'),
        (_bad(data, joints=inf_joints), 'joints[5, 3]', 'finite'),
        (_bad(data, joints=data.joints[:9], tip_positions=data.tip_positions[:9]), 'joints',
         'too few'),
        (_bad(data, joints=pushed), 'joints[4]', 'beta'),
        (_bad(data, joints='abc'), 'joints', 'numbers'),
    ]
    for args, field, text in cases:
        with pytest.raises(CalibrationError) as info:
            cal.calibrate(nominal, parameters=PARAMETERS, step=STEP, **args)
        assert info.value.field == field and text in str(info.value), (field, info.value)
    for option, value in (('loss', 'l1'), ('step', 0.0), ('bounds', (1.0, 2.0)),
                          ('f_scale', -1.0), ('max_nfev', 0)):
        with pytest.raises(CalibrationError) as info:
            cal.calibrate(nominal, data.joints, data.tip_positions, PARAMETERS,
                          **{option: value})
        assert info.value.field == option
    with pytest.raises(CalibrationError) as info:
        cal.calibrate(nominal, data.joints, data.tip_positions, 'tube3.stiff')
    assert info.value.field == 'parameters'


def test_data_that_cannot_tell_the_parameters_apart_are_reported(nominal, data):
    """One configuration measured 12 times: 3 numbers cannot determine 4 scales."""
    joints = np.repeat(data.joints[:1], 12, axis=0)
    tips = np.repeat(data.tip_positions[:1], 12, axis=0)
    outcome = cal.calibrate(nominal, joints, tips, PARAMETERS, step=STEP)
    assert not outcome.success and outcome.status == SolverStatus.SINGULAR
    assert 'not identifiable' in outcome.message


@pytest.mark.parametrize('suffix', ['.csv', '.npz'])
def test_measurement_files_round_trip(data, tmp_path, suffix):
    path = tmp_path / f'data{suffix}'
    cal.save_measurements(path, data)
    loaded = cal.load_measurements(path, 5)
    np.testing.assert_array_equal(loaded.joints, data.joints)
    np.testing.assert_array_equal(loaded.tip_positions, data.tip_positions)


def test_csv_columns_by_name_extra_columns_and_errors(tmp_path):
    path = tmp_path / 'd.csv'
    path.write_text('# tracker log\nt,z,y,x,q5,q4,q3,q2,q1\n0.1,3,2,1,0.5,0.4,0.3,0.2,0.1\n')
    loaded = cal.load_measurements(path, 5)
    assert loaded.joints.tolist() == [[0.1, 0.2, 0.3, 0.4, 0.5]]
    assert loaded.tip_positions.tolist() == [[1.0, 2.0, 3.0]]
    path.write_text('q1,q2,q3,q4,x,y,z\n')
    with pytest.raises(CalibrationError, match="lacks column 'q5'") as info:
        cal.load_measurements(path, 5)
    assert info.value.field == f'{path}:1'
    path.write_text('q1,q2,q3,q4,q5,x,y,z\n0,0,0,0,0,0,0,0\n0,0,0,0,0,oops,0,0\n')
    with pytest.raises(CalibrationError, match='not a number') as info:
        cal.load_measurements(path, 5)
    assert info.value.field == f'{path}:3:x'
    np.savez(tmp_path / 'd.npz', q1=np.zeros(2))
    with pytest.raises(CalibrationError, match='missing array'):
        cal.load_measurements(tmp_path / 'd.npz', 5)
    with pytest.raises(CalibrationError, match='.csv or .npz'):
        cal.load_measurements(tmp_path / 'd.txt', 5)


def test_simulated_configurations_lie_in_the_operating_limits(nominal, data):
    joint_map = cal.default_joint_map(nominal)
    betas, alphas, insertion = cal._mechanics_configurations(data.joints, joint_map)
    for k, q in enumerate(data.joints):        # the vectorized map is the joint map's
        beta, alpha, z = joint_map.to_mechanics(q)
        assert np.allclose(betas[k], beta) and np.allclose(alphas[k], alpha)
        assert insertion[k] == z
    assert all(not joint_map.violated_limits(q) for q in data.joints)
    again = cal.simulate_measurements(load_tubeset(TRUE_FILE), 80, noise=NOISE, seed=7,
                                      step=STEP)
    np.testing.assert_array_equal(again.tip_positions, data.tip_positions)   # fixed seed
    noise = data.tip_positions - data.true_tip_positions
    assert 0.8 * NOISE < noise.std() < 1.2 * NOISE


def test_cli_from_a_data_file(data, tmp_path, capsys):
    csv_file = tmp_path / 'data.csv'
    cal.save_measurements(csv_file, data)
    output = tmp_path / 'calibrated.yaml'
    code = main(['calibrate', '--tubes', str(NOMINAL_FILE), '--data', str(csv_file),
                 '--parameters', ','.join(PARAMETERS), '--step', str(STEP),
                 '--output', str(output), '--json'])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report['success'] and report['output'] == str(output)
    assert report['parameters'] == list(PARAMETERS) and len(report['standard_errors']) == 4
    assert report['rms_before_mm'] > 2.0 and report['rms_after_mm'] < 1.0
    text = output.read_text()
    assert f'# Command: {report["command"]}' in text and '--data' in report['command']
    np.testing.assert_allclose(
        cal.scales_between(load_tubeset(NOMINAL_FILE), load_tubeset(output), PARAMETERS),
        report['scales'], rtol=1e-12)


def test_cli_simulates_and_prints_a_table(tmp_path, capsys):
    code = main(['calibrate', '--tubes', str(NOMINAL_FILE), '--simulate', '40',
                 '--true-tubes', str(TRUE_FILE), '--seed', '3', '--check', '10',
                 '--parameters', ','.join(PARAMETERS), '--step', str(STEP)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert re.search(r'tube3\.stiffness\s+1\.\d{5}\s+0\.\d{5}\s+1\.11888', out), out
    assert 'tip residual RMS (3-D)' in out and 'calibrated  0.' in out
    assert not list(tmp_path.iterdir())           # no --output: nothing written


@pytest.mark.parametrize('args, text', [
    (['--data', 'x.csv', '--parameters', 'tube9.stiffness'], 'tubes 1 to 3'),
    (['--simulate', '20', '--parameters', 'tube3.stiffness'], '--true-tubes'),
    (['--data', 'missing.csv', '--parameters', 'tube3.stiffness'], 'cannot read'),
    (['--data', 'x.csv', '--parameters', 'tube3.stiffness', '--output', 'o.txt'], '.yaml'),
])
def test_cli_invalid_input_exits_2(args, text, capsys):
    assert main(['calibrate', '--tubes', str(NOMINAL_FILE)] + args) == 2
    assert text in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# The shipped file

FIXED_JOINTS = [[0.0, np.pi, 0.0, 0.0, 0.05], [0.5, 2.5, 1.5, 0.03, 0.11],
                [-1.0, 3.0, 2.0, -0.02, 0.01], [2.0, 4.5, 0.0, 0.08, 0.14],
                [0.0, 1.8, np.pi, 0.05, 0.136], [1.0, 5.5, 1.5, -0.04, -0.02]]


def _header_scales(text: str) -> dict[str, tuple[float, float]]:
    return {m[1]: (float(m[2]), float(m[3]))
            for m in re.finditer(r'^#   (\S+)\s+([\d.]+) \+- ([\d.]+)$', text, re.M)}


def test_the_shipped_calibrated_file(nominal, truth):
    text = CALIBRATED_FILE.read_text()
    calibrated = load_tubeset(CALIBRATED_FILE)
    assert calibrated.content_hash() not in (nominal.content_hash(), truth.content_hash())
    header = _header_scales(text)
    assert tuple(header) == PARAMETERS
    found = cal.scales_between(nominal, calibrated, PARAMETERS)
    true = cal.scales_between(nominal, truth, PARAMETERS)
    for k, name in enumerate(PARAMETERS):
        scale, error = header[name]
        assert abs(found[k] - scale) < 1e-5            # the header describes the content
        assert 0.0 < error < 0.01
        assert abs(found[k] - true[k]) < 4.0 * error   # and it is near the truth
    joint_map = cal.default_joint_map(nominal)
    tips, ok = cal.model_tip_positions(truth, FIXED_JOINTS, joint_map)
    assert ok.all()
    errors = {}
    for label, tubes in (('nominal', nominal), ('calibrated', calibrated)):
        model, ok = cal.model_tip_positions(tubes, FIXED_JOINTS, joint_map)
        assert ok.all()
        errors[label] = np.linalg.norm(model - tips, axis=1)
    assert errors['calibrated'].max() < 0.2e-3, errors
    assert errors['nominal'].min() > 0.8e-3 and np.median(errors['nominal']) > 1.5e-3, errors


@pytest.mark.slow
def test_the_shipped_file_is_what_its_command_makes(tmp_path, capsys, monkeypatch):
    """Run the header's command again (300 configurations, 1 mm step: a few seconds)."""
    text = CALIBRATED_FILE.read_text()
    command = next(line for line in text.splitlines() if line.startswith('# Command: '))
    argv = shlex.split(command[len('# Command: '):])
    assert argv[:2] == ['ctr-models', 'calibrate']
    argv = argv[1:]
    argv[argv.index('--output') + 1] = str(tmp_path / 'again.yaml')
    monkeypatch.chdir(ROOT)                            # the command's paths are relative
    assert main(argv + ['--check', '0', '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    header = _header_scales(text)
    for name, scale in zip(report['parameters'], report['scales']):
        assert abs(scale - header[name][0]) < 1e-5

"""Tests of ``ctr-models fk`` (in-process, through ctr_models.cli.main)."""
import json
from pathlib import Path

import numpy as np
import pytest

from ctr_models.cli import main
from ctr_models.mechanics import MechanicsModel
from ctr_models.tubeset import load_tubeset

# the first, bistable seed-002 tube set (transmissions 100/150/200 mm; see the file)
SEED002 = str(Path(__file__).resolve().parent / 'data' / 'seed002_bistable_three_tube.yaml')
BETA = '-0.1,-0.15,-0.236'
ALPHA = '0,1,-2'
KEYS = {'tip_position', 'tip_rotation', 'base_torques', 'success', 'status', 'residual', 'nit'}


def run_json(capsys, argv):
    status = main(argv)
    captured = capsys.readouterr()
    return status, json.loads(captured.out), captured.err


@pytest.mark.parametrize('spelling', ['separate', 'equals'])
def test_negative_lists_parse_in_both_spellings_and_json_matches_library(capsys, spelling):
    if spelling == 'separate':
        argv = ['fk', '--tubes', SEED002, '--beta', BETA, '--alpha', ALPHA, '--json']
    else:
        argv = ['fk', '--tubes', SEED002, f'--beta={BETA}', f'--alpha={ALPHA}', '--json']
    status, report, _ = run_json(capsys, argv)
    assert status == 0
    assert KEYS <= set(report)
    expected = MechanicsModel(load_tubeset(SEED002)).solve([-0.1, -0.15, -0.236], [0, 1, -2])
    assert report['success'] is True
    assert np.allclose(report['tip_position'], expected.tip_position, atol=1e-14)
    assert np.allclose(report['tip_rotation'], expected.tip_rotation, atol=1e-14)
    assert np.allclose(report['base_torques'], expected.base_torques, atol=1e-16)
    assert report['nit'] == expected.nit and report['status'] == 'CONVERGED'
    assert report['residual'] <= 1e-10


def test_tip_force_changes_the_tip(capsys):
    base = ['fk', '--tubes', SEED002, '--beta', BETA, '--alpha', ALPHA, '--json']
    _, free, _ = run_json(capsys, base)
    status, loaded, _ = run_json(capsys, base + ['--force', '-0.2,0,0'])
    assert status == 0 and loaded['success']
    assert loaded['tip_position'][0] < free['tip_position'][0] - 1e-3   # pushed towards -x


def test_fast_model_with_base_torques(capsys):
    _, mech, _ = run_json(capsys, ['fk', '--tubes', SEED002, '--beta', BETA, '--alpha', ALPHA,
                                   '--json'])
    torques = ','.join(repr(t) for t in mech['base_torques'])
    status, fast, _ = run_json(capsys, ['fk', '--tubes', SEED002, '--beta', BETA, '--alpha',
                                        ALPHA, '--model', 'fast', '--base-torque', torques,
                                        '--json'])
    assert status == 0 and fast['success'] and fast['residual'] is None
    assert KEYS <= set(fast)
    gap = np.linalg.norm(np.subtract(fast['tip_position'], mech['tip_position']))
    assert 0 < gap < 5e-4


def test_human_readable_output(capsys):
    assert main(['fk', '--tubes', SEED002, '--beta', BETA, '--alpha', ALPHA]) == 0
    out = capsys.readouterr().out
    assert 'tip position (m)' in out and 'base torques (N*m)' in out and 'tube3=' in out


@pytest.mark.parametrize('extra, needle', [
    (['--beta', '-0.1,0.15,-0.2', '--alpha', ALPHA], 'beta[1]: must be <= 0'),
    (['--beta', '-0.1,-0.15', '--alpha', ALPHA], '--beta: expected 3 values'),
    (['--beta', BETA, '--alpha', ALPHA, '--model', 'fast'], '--base-torque: required'),
    (['--beta', BETA, '--alpha', ALPHA, '--base-torque', '0,0,0'], '--base-torque: only'),
    (['--beta', BETA, '--alpha', ALPHA, '--step', '0'], 'step: must be'),
])
def test_invalid_input_exits_non_zero_with_message(capsys, extra, needle):
    status = main(['fk', '--tubes', SEED002] + extra)
    err = capsys.readouterr().err
    assert status == 2
    assert needle in err


def test_missing_tube_file_and_bad_numbers(capsys, tmp_path):
    assert main(['fk', '--tubes', str(tmp_path / 'none.yaml'), '--beta', BETA,
                 '--alpha', ALPHA]) == 2
    assert 'cannot read tube-set file' in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:         # argparse: not a number list
        main(['fk', '--tubes', SEED002, '--beta', '-0.1,abc,0', '--alpha', ALPHA])
    assert exit_info.value.code == 2
    assert 'not a comma-separated list of numbers' in capsys.readouterr().err


def test_solver_failure_exits_one(capsys):
    # The fast model meets eq (11)'s singularity: all tubes aligned, tube 3 fully out,
    # bending towards +x past 90 deg.
    status = main(['fk', '--tubes', SEED002, '--beta', '-0.1,-0.15,-0.2', '--alpha', '0,0,0',
                   '--model', 'fast', '--base-torque', '0,0,0', '--json'])
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert status == 1
    assert report['success'] is False and report['tip_position'] is None
    assert 'singular' in captured.err

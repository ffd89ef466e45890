"""Tests of the ``ctr-models fit`` and ``ctr-models ik`` commands."""
import json
from pathlib import Path

import numpy as np
import pytest
from test_fourier import random_model

from ctr_models.cli import main
from ctr_models.fourier import FourierModel

TUBES = Path(__file__).resolve().parents[3] / 'config/tubesets/seed002_three_tube.yaml'


@pytest.mark.slow
def test_fit_writes_a_model_and_reuses_the_cache(tmp_path, capsys):
    output = tmp_path / 'model.json'
    args = ['fit', '--tubes', str(TUBES), '--grid', '5', '--order', '2', '-o', str(output),
            '--holdout', '10', '--cache-dir', str(tmp_path / 'cache'), '--no-progress']
    assert main(args) == 0
    first = capsys.readouterr().out
    assert 'dataset computed' in first and 'holdout:' in first and 'mm' in first
    model = FourierModel.load(output)
    assert model.order == 2 and model.n_coefficients == 125
    assert model.joint_map.joint_names[3:] == ('outer_translation', 'tube3_translation')
    assert main(args + ['--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['dataset_from_cache'] is True
    assert report['grid_points'] == 125
    assert report['holdout_errors']['count'] + report['holdout_errors']['failed_mechanics'] == 10
    np.testing.assert_array_equal(FourierModel.load(output).coefficients, model.coefficients)


def test_fit_rejects_bad_input(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\ntubes: []\n')
    assert main(['fit', '--tubes', str(bad), '-o', str(tmp_path / 'm.json')]) == 2
    assert 'bad.yaml' in capsys.readouterr().err
    assert main(['fit', '--tubes', str(TUBES), '--grid', '3', '-o',
                 str(tmp_path / 'm.json')]) == 2
    assert 'grid' in capsys.readouterr().err
    assert main(['fit', '--tubes', str(TUBES), '-o', str(tmp_path / 'm.txt')]) == 2
    assert '.json or .npz' in capsys.readouterr().err
    assert not (tmp_path / 'm.json').exists()


@pytest.fixture
def model_file(tmp_path):
    model = random_model(order=2, seed=21)
    return model, model.save(tmp_path / 'model.json')


def test_ik_reaches_a_reachable_goal(model_file, capsys):
    model, path = model_file
    joints = [0.4, -1.0, 2.0, 0.01, 0.03]
    goal = model.evaluate(joints)
    position = ','.join(f'{x:.17g}' for x in goal.position)
    direction = ','.join(f'{x:.17g}' for x in goal.direction)
    # both spellings of negative lists parse
    assert main(['ik', '--model', str(path), '--position', position, '--direction', direction,
                 '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['success'] and result['position_residual_m'] < 1e-8
    assert result['status'] == 'CONVERGED' and result['nit'] >= 1   # the status by name
    reached = model.evaluate(result['joints'])
    np.testing.assert_allclose(reached.position, goal.position, atol=1e-8)
    assert main(['ik', '--model', str(path), f'--position={position}',
                 f'--direction={direction}']) == 0
    text = capsys.readouterr().out
    assert 'converged' in text and 'tube3_translation' in text and 'deg' in text


def test_ik_unreachable_and_invalid(model_file, capsys):
    _, path = model_file
    assert main(['ik', '--model', str(path), '--position', '0,0,5', '--direction', '0,0,1',
                 '--max-iterations', '30']) == 1
    out = capsys.readouterr().out
    assert 'not reached' in out or 'iteration limit' in out
    assert main(['ik', '--model', str(path), '--position', '0,0,5', '--direction', '0,0,1',
                 '--max-iterations', '30', '--json']) == 1
    result = json.loads(capsys.readouterr().out)
    assert not result['success'] and result['status'] in ('STALLED', 'ITERATION_LIMIT')
    assert main(['ik', '--model', str(path), '--position', '0,0,0.2',
                 '--direction', '0,0,0']) == 2
    assert 'goal_direction' in capsys.readouterr().err
    assert main(['ik', '--model', str(path), '--position', '0,0,0.2', '--direction', '0,0,1',
                 '--initial', '-0.1,0']) == 2
    assert 'initial_joints' in capsys.readouterr().err
    assert main(['ik', '--model', str(path.parent / 'none.json'), '--position', '0,0,0.2',
                 '--direction', '0,0,1']) == 2
    assert 'none.json' in capsys.readouterr().err

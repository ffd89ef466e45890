"""``ctr-models fk``: forward kinematics with the mechanics model or the fast model.

Exit status: 0 on success, 1 when the solver does not converge (or the fast model meets its
theta_2 = 90 deg singularity), 2 on invalid input (bad options, tube-set file, configuration).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from ctr_models import json_util as strict_json
from ctr_models.cli_util import float_list

EXIT_OK = 0
EXIT_SOLVER_FAILED = 1
EXIT_INVALID_INPUT = 2


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``fk`` sub-command."""
    parser = subparsers.add_parser(
        'fk', help='forward kinematics: tip pose for tube translations and rotations',
        description='Tip pose of a concentric tube robot (SI units: m, rad, N, N*m). '
                    'beta_i <= 0 is tube i\'s proximal end relative to the entry point, '
                    'alpha_i its actuator rotation; tubes are listed outermost first.')
    parser.add_argument('--tubes', required=True, metavar='FILE', help='tube-set YAML file')
    parser.add_argument('--beta', required=True, type=float_list(), metavar='b1,b2,...',
                        help='proximal-end positions (m, <= 0), one per tube')
    parser.add_argument('--alpha', required=True, type=float_list(), metavar='a1,a2,...',
                        help='actuator rotations (rad), one per tube')
    parser.add_argument('--force', type=float_list(3), metavar='fx,fy,fz',
                        help='tip force in ctr_base (N); mechanics model only')
    parser.add_argument('--moment', type=float_list(3), metavar='mx,my,mz',
                        help='tip moment in ctr_base (N*m); mechanics model only')
    parser.add_argument('--model', choices=('mechanics', 'fast'), default='mechanics',
                        help='mechanics: boundary-value model (default); fast: seed-000 '
                             'Euler-angle model seeded by --base-torque')
    parser.add_argument('--base-torque', type=float_list(), metavar='t1,t2,...',
                        help='measured base torque per tube (N*m), required by --model fast')
    parser.add_argument('--step', type=float, default=1e-3,
                        help='mechanics integration step (m, default 0.001)')
    parser.add_argument('--segment-length', type=float, default=0.01,
                        help='fast-model segment length (m, default 0.01)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.set_defaults(func=run, negative_list_options=(
        '--beta', '--alpha', '--force', '--moment', '--base-torque'))
    return parser


def run(args) -> int:
    """Evaluate the requested model and print the result; return the exit status."""
    from ctr_models.fast_model import FastModel
    from ctr_models.mechanics import MechanicsModel
    from ctr_models.tubeset import load_tubeset

    try:
        tubeset = load_tubeset(args.tubes)
        _check_arguments(args, tubeset.n_tubes)
        if args.model == 'mechanics':
            model = MechanicsModel(tubeset, step=args.step)
            result = model.solve(args.beta, args.alpha, tip_force=args.force,
                                 tip_moment=args.moment)
            report = {'model': 'mechanics', **result.summary(),
                      'residual': result.residual,
                      'base_torques': result.base_torques.tolist()}
        else:
            model = FastModel(tubeset, segment_length=args.segment_length)
            result = model.evaluate(args.beta, args.alpha, args.base_torque)
            # not iterative: no status of the solver vocabulary, no iterations
            report = {'model': 'fast', 'status': None, 'residual': None, 'nit': 0, 'nfev': 1,
                      'segments': result.segments,
                      'base_torques': list(args.base_torque)}
    except ValueError as error:       # TubeSetError, MechanicsError, FastModelError
        print(f'ctr-models fk: error: {error}', file=sys.stderr)
        return EXIT_INVALID_INPUT
    report.update({
        'success': result.success, 'message': result.message,
        'tip_position': _finite_or_none(result.tip_position),
        'tip_rotation': _finite_or_none(result.tip_rotation)})
    if args.json:
        print(strict_json.dumps(report))
    else:
        print(_human_report(tubeset, report))
    if not result.success:
        print(f'ctr-models fk: {args.model} model failed: {result.message}', file=sys.stderr)
        return EXIT_SOLVER_FAILED
    return EXIT_OK


def _check_arguments(args, n_tubes: int) -> None:
    for name in ('beta', 'alpha'):
        values = getattr(args, name)
        if len(values) != n_tubes:
            raise ValueError(f'--{name}: expected {n_tubes} values (one per tube), '
                             f'got {len(values)}')
    if args.model == 'fast':
        if args.base_torque is None:
            raise ValueError('--base-torque: required with --model fast')
        if len(args.base_torque) != n_tubes:
            raise ValueError(f'--base-torque: expected {n_tubes} values (one per tube), '
                             f'got {len(args.base_torque)}')
        for name in ('force', 'moment'):
            if getattr(args, name) is not None:
                raise ValueError(f'--{name}: the fast model takes no tip load')
    elif args.base_torque is not None:
        raise ValueError('--base-torque: only used with --model fast (the mechanics model '
                         'computes the base torques)')


def _finite_or_none(array: np.ndarray):
    return array.tolist() if np.all(np.isfinite(array)) else None


def _human_report(tubeset, report: dict) -> str:
    lines = [f'model: {report["model"]}  tube set: {tubeset.name}',
             f'success: {report["success"]} ({report["message"]})']
    if report['tip_position'] is not None:
        p = np.array(report['tip_position'])
        lines.append('tip position (m):  ' + '  '.join(f'{v:+.6f}' for v in p)
                     + '   (mm: ' + '  '.join(f'{1e3 * v:+.3f}' for v in p) + ')')
        lines.append('tip rotation:')
        lines.extend('  ' + '  '.join(f'{v:+.6f}' for v in row)
                     for row in report['tip_rotation'])
    lines.append('base torques (N*m): ' + '  '.join(
        f'{tube.name}={torque:+.6e}' for tube, torque in zip(tubeset.tubes,
                                                            report['base_torques'])))
    residual = report['residual']
    lines.append(f'residual: {"n/a" if residual is None else f"{residual:.3e} 1/m"}  '
                 f'iterations: {report["nit"]}')
    return '\n'.join(lines)

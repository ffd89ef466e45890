"""``ctr-models ik``: joints reaching a tip position and direction on a Fourier model."""
from __future__ import annotations

import math
from pathlib import Path
import sys

from ctr_models import json_util as strict_json
from ctr_models.cli_util import float_list


def add_parser(subparsers) -> None:
    """Register the ``ik`` sub-command."""
    parser = subparsers.add_parser(
        'ik', help='inverse kinematics on a fitted Fourier model',
        description='Solve for the joints that put the tip at --position (m, robot base frame) '
                    'pointing along --direction, by Levenberg-Marquardt on the Fourier model. '
                    'Exit status 0: reached; 1: not reached (the nearest configuration found '
                    'is printed); 2: invalid input.')
    parser.add_argument('--model', required=True, type=Path, help='model file from "fit"')
    parser.add_argument('--position', required=True, type=float_list(3), metavar='X,Y,Z',
                        help='goal tip position (m)')
    parser.add_argument('--direction', required=True, type=float_list(3), metavar='DX,DY,DZ',
                        help='goal tip direction (normalized here)')
    parser.add_argument('--initial', type=float_list(), default=None, metavar='Q1,...',
                        help='initial joints (rad, m) in the model\'s joint order; default: '
                             'a deterministic multi-start')
    parser.add_argument('--max-iterations', type=int, default=200)
    parser.add_argument('--json', action='store_true', help='print the result as JSON (SI)')
    parser.set_defaults(func=run, negative_list_options=('--position', '--direction',
                                                         '--initial'))


def run(args) -> int:
    """Solve and print; exit 0 if reached, 1 if not, 2 on invalid input."""
    from ctr_models.fourier import FourierModel
    from ctr_models.ik import IKSolver
    try:
        model = FourierModel.load(args.model)
        # an offline query, not the 1 kHz loop: no wall-clock cap that matters
        solver = IKSolver(model, max_iterations=args.max_iterations, time_limit_s=60.0)
        result = solver.solve(args.position, args.direction, initial_joints=args.initial)
    except ValueError as error:
        print(f'ctr-models ik: error: {error}', file=sys.stderr)
        return 2
    names = model.joint_map.joint_names
    if args.json:
        print(strict_json.dumps({
            **result.summary(),
            'joint_names': list(names), 'joints': result.joints.tolist(),
            'position_residual_m': result.position_residual,
            'direction_residual_rad': result.direction_residual,
        }, indent=2))
    else:
        print(result.message)
        for name, value in zip(names, result.joints, strict=True):
            shown = (f'{math.degrees(value):10.4f} deg' if name.endswith('rotation')
                     else f'{value * 1e3:10.4f} mm')
            print(f'  {name:<20s} {shown}')
    return 0 if result.success else 1

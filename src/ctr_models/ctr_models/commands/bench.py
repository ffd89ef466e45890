"""``ctr-models bench``: speed benchmarks (median, p99, max per call, and the machine).

Each suite is a module ``ctr_models.benchmarks.<suite>`` with ``run(args) -> int``; ``args``
carries ``quick`` (smaller sizes for a fast check), ``tubes`` (tube-set file) and ``repeats``
(timed calls per figure, None = the suite's default). A suite that cannot be imported is
reported and skipped.
"""
from __future__ import annotations

import importlib
from pathlib import Path
import sys

SUITES = ('mechanics', 'fourier')
DEFAULT_TUBES = Path('config') / 'tubesets' / 'seed002_three_tube.yaml'


def add_parser(subparsers):
    """Register the ``bench`` sub-command."""
    parser = subparsers.add_parser(
        'bench', help='speed benchmarks (median, p99, max; machine description)',
        description='Run the speed benchmarks of the mechanics model, the fast model and the '
                    'Fourier model / inverse kinematics. Timings are wall-clock per call on a '
                    'possibly shared machine: run more than once.')
    parser.add_argument('--suite', choices=SUITES + ('all',), default='all',
                        help='which benchmark suite (default all)')
    parser.add_argument('--quick', action='store_true',
                        help='smaller sizes (e.g. a 10x10x10 grid instead of 40x40x40)')
    parser.add_argument('--tubes', default=str(DEFAULT_TUBES), metavar='FILE',
                        help=f'tube-set YAML file (default {DEFAULT_TUBES})')
    parser.add_argument('--repeats', type=int, default=None,
                        help='timed calls per figure (default: the suite\'s own)')
    parser.set_defaults(func=run, negative_list_options=())
    return parser


def run(args) -> int:
    """Run the selected suites; return non-zero if any suite that ran failed."""
    if args.repeats is not None and args.repeats < 1:
        print('ctr-models bench: error: --repeats: must be >= 1', file=sys.stderr)
        return 2
    suites = SUITES if args.suite == 'all' else (args.suite,)
    status = 0
    for name in suites:
        try:
            module = importlib.import_module(f'ctr_models.benchmarks.{name}')
        except ImportError as error:
            print(f'[{name}] benchmark suite not available ({error}); skipped')
            continue
        print(f'[{name}]')
        status = max(status, int(module.run(args) or 0))
    return status

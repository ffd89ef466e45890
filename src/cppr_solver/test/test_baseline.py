"""The fast solver against the paper-style baseline (full state, eqs. 12-13 literally)."""
import numpy as np
import pytest

from cppr_solver.baseline import BaselineSolver
from cppr_solver.paper import PAPER_LOAD_N

pytestmark = pytest.mark.slow


@pytest.mark.parametrize('q, loads', [
    ([0.0, -3e-3], {}),
    ([0.0, 1e-3], {'tip_force': [0.0, PAPER_LOAD_N, 0.0]}),
])   # mid-span loads and Case 3 are compared by `cppr-solver bench` (minutes)
def test_case1_fast_solver_matches_the_baseline(case1, solver1, q, loads):
    fast = solver1.solve(q, warm_start=None, **loads)
    base = BaselineSolver(case1).solve(q, **loads)
    assert fast.success and base.success, base.message
    # Same minimum: tips within 0.001 mm (goal 0.01 mm). The energies differ by the fast
    # solver's 12-step RK4 error: relative 1e-6 of the elastic energy, plus, under load, the
    # work of the force over a tip discrepancy below 1e-6 m.
    gap = np.linalg.norm(fast.tip_position - base.tip_position)
    assert gap < 1e-6
    force = np.linalg.norm(loads.get('tip_force', np.zeros(3)))
    assert abs(fast.energy - base.energy) < 1e-6 * fast.elastic_energy + force * 1e-6


def test_baseline_rejects_multi_segment_cases():
    from conftest import CONFIG
    from cppr_solver.case import load_case

    with pytest.raises(ValueError, match='case: the baseline handles one segment'):
        BaselineSolver(load_case(CONFIG / 'dual_segment.yaml'))

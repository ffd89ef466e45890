import dataclasses
from pathlib import Path

import pytest

from cppr_solver.case import load_case
from cppr_solver.solver import CpprSolver

CONFIG = Path(__file__).resolve().parents[3] / 'config' / 'cppr'


@pytest.fixture(scope='session')
def case1():
    return load_case(CONFIG / 'case1.yaml')


@pytest.fixture(scope='session')
def case2():
    return load_case(CONFIG / 'case2.yaml')


@pytest.fixture(scope='session')
def case3():
    return load_case(CONFIG / 'case3.yaml')


@pytest.fixture(scope='session')
def solver1(case1):
    return CpprSolver(case1)


@pytest.fixture(scope='session')
def case1_no_tip(case1):
    """Case 1 without the rigid tip section (beam formulas apply at s_1 = L)."""
    seg = dataclasses.replace(case1.segments[0], tip_length=0.0)
    return dataclasses.replace(case1, segments=(seg,))


@pytest.fixture(scope='session')
def solver1_no_tip(case1_no_tip):
    return CpprSolver(case1_no_tip)

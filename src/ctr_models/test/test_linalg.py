"""Tests of the one dense linear solver the compiled kernels share (ctr_models._linalg)."""
import numpy as np
import pytest

from ctr_models._linalg import solve_in_place


def solve(mat, rhs, tolerance=0.0):
    out = np.full(len(rhs), np.nan)
    ok = solve_in_place(np.array(mat, dtype=float), np.array(rhs, dtype=float), out,
                        tolerance)
    return ok, out


@pytest.mark.parametrize('size', [1, 2, 5, 8])
def test_matches_lapack_on_random_systems(size):
    rng = np.random.default_rng(size)
    for _ in range(50):
        mat = rng.standard_normal((size, size)) + 0.1 * np.eye(size)
        rhs = rng.standard_normal(size)
        ok, out = solve(mat, rhs)
        assert ok
        np.testing.assert_allclose(out, np.linalg.solve(mat, rhs), rtol=1e-9, atol=1e-12)


def test_pivots_past_a_zero_diagonal():
    # without row exchanges the first pivot is 0: a solver without pivoting fails here
    ok, out = solve([[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [4.0, -3.0, 8.0]], [1.0, 2.0, 3.0])
    assert ok
    np.testing.assert_allclose(out, np.linalg.solve(
        [[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [4.0, -3.0, 8.0]], [1.0, 2.0, 3.0]), rtol=1e-12)


def test_singular_zero_and_non_finite_matrices_are_refused():
    assert not solve([[1.0, 2.0], [2.0, 4.0]], [1.0, 1.0])[0]          # exactly singular
    assert not solve(np.zeros((3, 3)), np.ones(3))[0]
    assert not solve([[1.0, np.nan], [0.0, 1.0]], [1.0, 1.0])[0]
    assert not solve([[np.inf, 0.0], [0.0, 1.0]], [1.0, 1.0])[0]


def test_pivot_tolerance_is_relative_to_the_largest_entry():
    nearly = [[1e6, 0.0], [0.0, 1e-8]]          # pivot ratio 1e-14
    assert solve(nearly, [1.0, 1.0], tolerance=0.0)[0]
    assert not solve(nearly, [1.0, 1.0], tolerance=1e-13)[0]
    assert solve([[1e6, 0.0], [0.0, 1e-6]], [1.0, 1.0], tolerance=1e-13)[0]   # ratio 1e-12

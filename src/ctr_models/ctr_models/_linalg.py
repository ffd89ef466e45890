"""The one small dense linear solver of the compiled kernels (numba).

Private module. The systems are tiny (the IK's 5 x 5 damped normal equations at 1 kHz, the
mechanics model's 2-5 unknown shooting Jacobian), so a plain Gaussian elimination on
preallocated arrays beats a LAPACK call (numba's ``np.linalg.solve`` allocates and copies).
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def solve_in_place(mat, rhs, out, pivot_tolerance):  # pragma: no cover - jit
    """Solve ``mat @ out = rhs`` by Gaussian elimination with partial pivoting.

    ``mat`` (k, k) and ``rhs`` (k,) are overwritten (the caller passes copies it may lose).
    Returns False, leaving ``out`` unspecified, when ``mat`` is zero or not finite, or a pivot
    is not larger than ``pivot_tolerance`` times the largest |entry| of ``mat`` (0: only an
    exactly zero pivot counts as singular).
    """
    k = rhs.shape[0]
    scale = 0.0
    for i in range(k):
        for j in range(k):
            value = abs(mat[i, j])
            if not math.isfinite(value):
                return False
            if value > scale:
                scale = value
    if scale == 0.0:
        return False
    threshold = pivot_tolerance * scale
    for col in range(k):
        pivot = col
        for row in range(col + 1, k):
            if abs(mat[row, col]) > abs(mat[pivot, col]):
                pivot = row
        if abs(mat[pivot, col]) <= threshold:
            return False
        if pivot != col:
            for j in range(k):
                mat[col, j], mat[pivot, j] = mat[pivot, j], mat[col, j]
            rhs[col], rhs[pivot] = rhs[pivot], rhs[col]
        for row in range(col + 1, k):
            factor = mat[row, col] / mat[col, col]
            for j in range(col, k):
                mat[row, j] -= factor * mat[col, j]
            rhs[row] -= factor * rhs[col]
    for row in range(k - 1, -1, -1):
        acc = rhs[row]
        for j in range(row + 1, k):
            acc -= mat[row, j] * out[j]
        out[row] = acc / mat[row, row]
    return True

"""One result vocabulary for every iterative solver of the project (in the manner of scipy).

Every solver returns a result object that declares at least

    ``success`` (bool), ``status`` (:class:`SolverStatus`), ``message`` (str, for people),
    ``nit`` (iterations), ``nfev`` (evaluations of the residual or objective)

and its own named residuals with their units (e.g. ``residual`` 1/m in the mechanics model,
``position_residual`` m and ``direction_residual`` rad in the IK). The result classes derive
from :class:`SolverResult` and are dataclasses that refuse attributes they do not declare:
mutable ones with ``slots=True``, immutable ones ``frozen=True`` (not both: before Python
3.12 a frozen slots dataclass raises TypeError instead of FrozenInstanceError).

Users: the inverse kinematics (:mod:`ctr_models.ik`), the mechanics model
(:mod:`ctr_models.mechanics`), the equality-constrained SQP and the CPPR solver
(:mod:`cppr_solver.sqp`, :mod:`cppr_solver.solver`).
"""
from __future__ import annotations

import enum

__all__ = ['SolverResult', 'SolverStatus']


class SolverStatus(enum.IntEnum):
    """Why a solver stopped; the same value means the same thing in every solver.

    The numbers are fixed (never renumber): the compiled kernels return them as plain
    integers, and numba caches their code. JSON outputs print the name.
    """

    #: The solver's convergence test holds (tolerances met).
    CONVERGED = 0
    #: The iteration cap was reached before convergence.
    ITERATION_LIMIT = 1
    #: The wall-clock cap was reached before convergence.
    TIME_LIMIT = 2
    #: No step reduces the residual or merit function any more: a local minimum of the
    #: residual, e.g. a goal out of reach (the IK then returns the nearest configuration).
    STALLED = 3
    #: The linear system of a step is singular.
    SINGULAR = 4
    #: A model evaluation was not usable (non-finite values, or a degenerate output such as
    #: a zero tip direction).
    NUMERICAL_FAILURE = 5
    #: The iteration converged, but the constraints checked on the solution afterwards are
    #: violated by more than the stated tolerance.
    INFEASIBLE = 6
    #: The solution is not physical (e.g. a CPPR tube folded over its stiffness center).
    NONPHYSICAL = 7


class SolverResult:
    """Base of every solver result: ``success``, ``status``, ``message``, ``nit``, ``nfev``.

    Subclasses are ``@dataclass(slots=True)`` or ``@dataclass(frozen=True)`` classes that
    declare those fields (``message``
    may be a property built on demand, as in the 1 kHz IK) plus their residuals.
    """

    __slots__ = ()

    def summary(self) -> dict:
        """Return the common fields, JSON-ready (the status by name)."""
        return {'success': bool(self.success), 'status': SolverStatus(self.status).name,
                'message': str(self.message), 'nit': int(self.nit), 'nfev': int(self.nfev)}

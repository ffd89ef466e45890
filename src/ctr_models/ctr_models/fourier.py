"""Fourier-series kinematic model of a CTR (seed 002, eqs 1-3) and its offline fit.

Model (seed 002, eqs 1-3).  Each output coordinate ``y_j`` of the tip, expressed in the
frame of tube 1 at zero assembly rotation and insertion -- position x, y, z (m) and tip
direction dx, dy, dz (the z axis of the tip frame) -- is linear in its coefficients::

    y_j(v) = c_j^T phi(v),   phi(v) = h_1(v_1) (x) h_2(v_2) (x) ... (x) h_m(v_m)      (3)

with ``(x)`` the Kronecker product (first variable slowest) and the truncated real
Fourier basis of order q of variable ``v_i`` with wavelength ``lambda_i``::

    h_i(v) = [1, cos(w v), sin(w v), cos(2 w v), sin(2 w v), ..., sin(q w v)],
    w = 2 pi / lambda_i                                                             (2)

Eq 2 writes H as sum_k c_k e^{i k beta} for k = -q..q; for real outputs its real form is
the basis above, and the product of eq 1 expanded over the per-variable coefficients is
the tensor product of eq 3, with (2q + 1)^m terms (125 for q = 2 and seed 002's three
variables alpha_2, alpha_3, L_3).  The seed's count "(2n - 1)(2q + 1)" does not match its
own 125 (= 5^3); the tensor product does, and is used here.  Rotations have wavelength
2 pi; an extension's wavelength is a multiple (default 2) of its travel so that the
series need not take equal values at both ends of the travel.

The rigid rotation theta and insertion z of the tube assembly act on top:
``p = Rz(theta) y_p(v) + z e3``, ``d = Rz(theta) y_d(v) / |y_d(v)|``.  The evaluation and
its analytic Jacobian are numba kernels shared with :mod:`ctr_models.ik`.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
import hashlib
import json
import math
import os
from pathlib import Path
import time

import numba
import numpy as np

from ctr_models.joints import JointMap

OUTPUT_NAMES = ('x', 'y', 'z', 'dx', 'dy', 'dz')
DATASET_FORMAT = 1   # bump when the dataset layout or its generation changes
MODEL_FORMAT = 1


class FourierModelError(ValueError):
    """Invalid model content, file or evaluation input; ``field`` names the culprit."""

    def __init__(self, field: str, reason: str):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason


# ------------------------------------------------------------------------------------------
# Basis (eq 2) and tensor product (eq 3)

def basis_size(order: int, n_variables: int) -> int:
    """Return the number of coefficients per output, (2 order + 1)^n_variables."""
    return (2 * order + 1) ** n_variables


def basis_1d(values: np.ndarray, order: int, omega: float) -> np.ndarray:
    """Return the eq-2 basis [1, cos(w v), sin(w v), ...] of ``values``, shape (N, 2q+1)."""
    v = np.asarray(values, dtype=float).reshape(-1, 1)
    k = np.arange(1, order + 1) * omega
    out = np.empty((v.shape[0], 2 * order + 1))
    out[:, 0] = 1.0
    out[:, 1::2] = np.cos(v * k)
    out[:, 2::2] = np.sin(v * k)
    return out


def design_matrix(variables: np.ndarray, order: int, omegas: Sequence[float]) -> np.ndarray:
    """Return phi(v) (eq 3) for each row of ``variables`` (N, m); shape (N, (2q+1)^m)."""
    v = np.atleast_2d(np.asarray(variables, dtype=float))
    phi = np.ones((v.shape[0], 1))
    for i, omega in enumerate(omegas):
        h = basis_1d(v[:, i], order, omega)
        phi = (phi[:, :, None] * h[:, None, :]).reshape(v.shape[0], -1)
    return phi


@numba.njit(cache=True)
def tensor_basis_and_gradient(v, order, omegas, h, dh, phi, dphi):  # pragma: no cover - jit
    """Fill phi (P,) and dphi (m, P) = d phi / d v at ``v`` (m,); h, dh are (m, 2q+1) work."""
    m = v.shape[0]
    width = 2 * order + 1
    for i in range(m):
        h[i, 0] = 1.0
        dh[i, 0] = 0.0
        for k in range(1, order + 1):
            w = k * omegas[i]
            c = math.cos(w * v[i])
            s = math.sin(w * v[i])
            h[i, 2 * k - 1] = c
            h[i, 2 * k] = s
            dh[i, 2 * k - 1] = -w * s
            dh[i, 2 * k] = w * c
    # Kronecker products built in place, one variable at a time (first variable slowest):
    # new[a * width + b] = old[a] * h_i[b], walking a and b downwards so that no old value
    # is overwritten before it is read.  Row j of dphi uses dh_j at stage j.
    phi[0] = 1.0
    for j in range(m):
        dphi[j, 0] = 1.0
    size = 1
    for i in range(m):
        for a in range(size - 1, -1, -1):
            value = phi[a]
            for b in range(width - 1, -1, -1):
                phi[a * width + b] = value * h[i, b]
        for j in range(m):
            factors = dh if j == i else h
            for a in range(size - 1, -1, -1):
                value = dphi[j, a]
                for b in range(width - 1, -1, -1):
                    dphi[j, a * width + b] = value * factors[i, b]
        size *= width


@numba.njit(cache=True)
def model_outputs(coefficients, order, omegas, u, h, dh, phi, dphi, local, dlocal,
                  position, direction, jac_position, jac_direction):  # pragma: no cover - jit
    """Evaluate tip position/unit direction and their Jacobians w.r.t. ``u = (theta, z, v)``.

    coefficients (6, P); outputs position (3,), direction (3,), jac_* (3, 2 + m);
    local (6,), dlocal (6, m) are work arrays holding y(v) and dy/dv in tube 1's frame.
    Returns |y_d(v)| (the norm before normalization; 0 means an undefined direction).
    """
    m = omegas.shape[0]
    tensor_basis_and_gradient(u[2:], order, omegas, h, dh, phi, dphi)
    size = phi.shape[0]
    for r in range(6):
        acc = 0.0
        for p in range(size):
            acc += coefficients[r, p] * phi[p]
        local[r] = acc
        for j in range(m):
            acc = 0.0
            for p in range(size):
                acc += coefficients[r, p] * dphi[j, p]
            dlocal[r, j] = acc
    ct = math.cos(u[0])
    st = math.sin(u[0])
    # p = Rz(theta) y_p + z e3
    position[0] = ct * local[0] - st * local[1]
    position[1] = st * local[0] + ct * local[1]
    position[2] = local[2] + u[1]
    jac_position[0, 0] = -position[1]
    jac_position[1, 0] = position[0]
    jac_position[2, 0] = 0.0
    jac_position[0, 1] = 0.0
    jac_position[1, 1] = 0.0
    jac_position[2, 1] = 1.0
    for j in range(m):
        jac_position[0, 2 + j] = ct * dlocal[0, j] - st * dlocal[1, j]
        jac_position[1, 2 + j] = st * dlocal[0, j] + ct * dlocal[1, j]
        jac_position[2, 2 + j] = dlocal[2, j]
    # d = Rz(theta) y_d / |y_d|;  d(d)/dx = (I - d d^T) Rz d(y_d)/dx / |y_d|
    dx = ct * local[3] - st * local[4]
    dy = st * local[3] + ct * local[4]
    dz = local[5]
    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
    if norm == 0.0:
        for a in range(3):
            direction[a] = 0.0
            for j in range(2 + m):
                jac_direction[a, j] = 0.0
        return 0.0
    direction[0] = dx / norm
    direction[1] = dy / norm
    direction[2] = dz / norm
    for j in range(2 + m):
        if j == 0:     # d/dtheta Rz y_d = (-dy, dx, 0)
            r0, r1, r2 = -dy, dx, 0.0
        elif j == 1:   # insertion does not turn the tip
            r0, r1, r2 = 0.0, 0.0, 0.0
        else:
            r0 = ct * dlocal[3, j - 2] - st * dlocal[4, j - 2]
            r1 = st * dlocal[3, j - 2] + ct * dlocal[4, j - 2]
            r2 = dlocal[5, j - 2]
        along = direction[0] * r0 + direction[1] * r1 + direction[2] * r2
        jac_direction[0, j] = (r0 - along * direction[0]) / norm
        jac_direction[1, j] = (r1 - along * direction[1]) / norm
        jac_direction[2, j] = (r2 - along * direction[2]) / norm
    return norm


# ------------------------------------------------------------------------------------------
# The model

class ModelWorkspace:
    """Preallocated work arrays for :func:`model_outputs` (one per caller; not thread-safe)."""

    def __init__(self, order: int, n_variables: int):
        width, size = 2 * order + 1, basis_size(order, n_variables)
        self.h = np.empty((n_variables, width))
        self.dh = np.empty((n_variables, width))
        self.phi = np.empty(size)
        self.dphi = np.empty((n_variables, size))
        self.local = np.empty(6)
        self.dlocal = np.empty((6, n_variables))
        self.position = np.empty(3)
        self.direction = np.empty(3)
        self.jac_position = np.empty((3, 2 + n_variables))
        self.jac_direction = np.empty((3, 2 + n_variables))


@dataclass(frozen=True)
class ModelEvaluation:
    """Tip position (m) and unit direction in the robot base frame; Jacobians w.r.t. joints."""

    position: np.ndarray
    direction: np.ndarray
    jacobian_position: np.ndarray | None = None    # (3, n_joints), m per joint unit
    jacobian_direction: np.ndarray | None = None   # (3, n_joints), per joint unit


class FourierModel:
    """Tip position and direction as truncated Fourier series of the joint variables.

    ``coefficients`` is (6, P) with rows x, y, z, dx, dy, dz; ``wavelengths`` has one
    entry per model variable of ``joint_map`` (rad for rotations, m for extensions).
    """

    def __init__(self, coefficients: np.ndarray, order: int, wavelengths: Sequence[float],
                 joint_map: JointMap, version: int = 0, source: str = 'offline_fit',
                 metadata: Mapping | None = None):
        if not isinstance(order, (int, np.integer)) or order < 0:
            raise FourierModelError('order', f'must be a non-negative integer, got {order!r}')
        self.order = int(order)
        self.joint_map = joint_map
        lam = np.asarray(wavelengths, dtype=float).reshape(-1)
        if lam.size != joint_map.n_variables:
            raise FourierModelError(
                'wavelengths', f'expected {joint_map.n_variables} values '
                               f'({list(joint_map.variable_names)}), got {lam.size}')
        if not np.all(np.isfinite(lam)) or np.any(lam <= 0):
            raise FourierModelError('wavelengths', f'must be positive and finite, got {lam}')
        self.wavelengths = lam
        self.omegas = 2.0 * np.pi / lam
        size = basis_size(self.order, joint_map.n_variables)
        c = np.ascontiguousarray(np.asarray(coefficients, dtype=float))
        if c.shape != (len(OUTPUT_NAMES), size):
            raise FourierModelError(
                'coefficients', f'expected shape ({len(OUTPUT_NAMES)}, {size}) for order '
                                f'{order}, got {c.shape}')
        if not np.all(np.isfinite(c)):
            raise FourierModelError('coefficients', 'contains a non-finite value')
        self.coefficients = c
        self.version = int(version)
        if source not in ('offline_fit', 'rls'):
            raise FourierModelError('source', f"must be 'offline_fit' or 'rls', got {source!r}")
        self.source = source
        self.metadata = dict(metadata or {})
        self._work = ModelWorkspace(self.order, joint_map.n_variables)

    @property
    def n_coefficients(self) -> int:
        """Coefficients per output coordinate."""
        return self.coefficients.shape[1]

    @property
    def variable_names(self) -> tuple[str, ...]:
        """Fourier model variables, in phi's tensor-product order."""
        return self.joint_map.variable_names

    def with_coefficients(self, coefficients: np.ndarray, source: str,
                          version: int | None = None) -> FourierModel:
        """Return a copy with new coefficients (version defaults to this one + 1)."""
        return FourierModel(coefficients, self.order, self.wavelengths, self.joint_map,
                            self.version + 1 if version is None else version, source,
                            self.metadata)

    # -- evaluation --------------------------------------------------------------------------
    def regressor(self, variables: Sequence[float]) -> np.ndarray:
        """Return phi(v) (eq 3) for one vector of model variables."""
        v = np.asarray(variables, dtype=float)
        if v.shape != (self.joint_map.n_variables,):
            raise FourierModelError('variables', f'expected {self.joint_map.n_variables} values')
        return design_matrix(v[None, :], self.order, self.omegas)[0]

    def local_outputs(self, variables: np.ndarray) -> np.ndarray:
        """Return raw y(v) (N, 6) in tube 1's frame for (N, m) model variables."""
        return design_matrix(variables, self.order, self.omegas) @ self.coefficients.T

    def _evaluate_coordinates(self, u: np.ndarray) -> float:
        w = self._work
        return model_outputs(self.coefficients, self.order, self.omegas, u, w.h, w.dh, w.phi,
                             w.dphi, w.local, w.dlocal, w.position, w.direction,
                             w.jac_position, w.jac_direction)

    def evaluate(self, joints: Sequence[float]) -> ModelEvaluation:
        """Return the tip position and unit direction for a joint vector."""
        return self._evaluate(joints, with_jacobian=False)

    def evaluate_with_jacobian(self, joints: Sequence[float]) -> ModelEvaluation:
        """Return tip position, unit direction and their analytic Jacobians w.r.t. the joints."""
        return self._evaluate(joints, with_jacobian=True)

    def _evaluate(self, joints, with_jacobian: bool) -> ModelEvaluation:
        try:
            u = self.joint_map.joints_to_coordinates(joints)
        except ValueError as error:
            raise FourierModelError('joints', str(error)) from None
        norm = self._evaluate_coordinates(u)
        if norm == 0.0:
            raise FourierModelError('joints', 'the model direction vanishes at these joints')
        w = self._work
        if not with_jacobian:
            return ModelEvaluation(w.position.copy(), w.direction.copy())
        a = self.joint_map.coordinates_from_joints_matrix   # du/dq, constant
        return ModelEvaluation(w.position.copy(), w.direction.copy(),
                               w.jac_position @ a, w.jac_direction @ a)

    def to_local_measurement(self, joints: Sequence[float], position: Sequence[float],
                             direction: Sequence[float] | None = None):
        """Map a measured tip pose to tube 1's frame: ``(v, y_local)`` for RLS.

        ``y_local = Rz(theta)^T (p - z e3)`` (and ``Rz(theta)^T d``) so that each local
        coordinate equals c_j^T phi(v) (eq 3) and one M serves all of them (eqs 5-7).
        """
        try:
            u = self.joint_map.joints_to_coordinates(joints)
        except ValueError as error:
            raise FourierModelError('joints', str(error)) from None
        ct, st = math.cos(u[0]), math.sin(u[0])
        p = self._vector3(position, 'position')
        out = [ct * p[0] + st * p[1], -st * p[0] + ct * p[1], p[2] - u[1]]
        if direction is not None:
            d = self._vector3(direction, 'direction')
            out += [ct * d[0] + st * d[1], -st * d[0] + ct * d[1], d[2]]
        return u[2:].copy(), np.array(out)

    @staticmethod
    def _vector3(values, field: str) -> np.ndarray:
        a = np.asarray(values, dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise FourierModelError(field, f'expected 3 finite values, got {values!r}')
        return a

    # -- persistence -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Return a JSON-friendly description of the model (inverse of :meth:`from_dict`)."""
        return {
            'format': MODEL_FORMAT, 'order': self.order, 'version': self.version,
            'source': self.source, 'variable_names': list(self.variable_names),
            'wavelengths': self.wavelengths.tolist(), 'output_names': list(OUTPUT_NAMES),
            'coefficients': self.coefficients.tolist(),
            'joint_map': self.joint_map.to_dict(), 'metadata': self.metadata,
        }

    @classmethod
    def from_dict(cls, data: Mapping) -> FourierModel:
        """Build a model from :meth:`to_dict` output, naming any missing or bad field."""
        for key in ('format', 'order', 'wavelengths', 'coefficients', 'joint_map'):
            if key not in data:
                raise FourierModelError(key, 'missing from the model file')
        if data['format'] != MODEL_FORMAT:
            raise FourierModelError('format', f'unsupported model format {data["format"]!r}')
        joint_map = JointMap.from_dict(data['joint_map'])
        names = list(data.get('variable_names', joint_map.variable_names))
        if names != list(joint_map.variable_names):
            raise FourierModelError('variable_names', f'{names} do not match the joint map '
                                                      f'{list(joint_map.variable_names)}')
        if list(data.get('output_names', OUTPUT_NAMES)) != list(OUTPUT_NAMES):
            raise FourierModelError('output_names', f'expected {list(OUTPUT_NAMES)}')
        return cls(np.asarray(data['coefficients'], dtype=float), data['order'],
                   data['wavelengths'], joint_map, data.get('version', 0),
                   data.get('source', 'offline_fit'), data.get('metadata'))

    def save(self, path) -> Path:
        """Write the model to ``path`` (``.json``, or ``.npz`` holding the same JSON)."""
        path = Path(path)
        text = json.dumps(self.to_dict())
        if path.suffix == '.npz':
            np.savez(path, model_json=np.array(text))
        else:
            path.write_text(text, encoding='utf-8')
        return path

    @classmethod
    def load(cls, path) -> FourierModel:
        """Read a model written by :meth:`save`; errors name the file and the field."""
        path = Path(path)
        try:
            if path.suffix == '.npz':
                with np.load(path) as archive:
                    data = json.loads(str(archive['model_json']))
            else:
                data = json.loads(path.read_text(encoding='utf-8'))
        except (OSError, KeyError, ValueError) as error:
            raise FourierModelError(str(path), f'cannot read model file: {error}') from None
        try:
            return cls.from_dict(data)
        except ValueError as error:
            raise FourierModelError(str(path), str(error)) from None

    def to_message_fields(self) -> dict:
        """Return the fields of ``ctr_interfaces/msg/FourierModel`` (all but ``header``)."""
        return {
            'version': self.version, 'order': self.order,
            'variable_names': list(self.variable_names),
            'wavelengths': self.wavelengths.tolist(),
            'output_names': list(OUTPUT_NAMES),
            'coefficients_per_output': self.n_coefficients,
            'coefficients': self.coefficients.reshape(-1).tolist(),
            'source': self.source,
        }

    @classmethod
    def from_message_fields(cls, fields: Mapping, joint_map: JointMap) -> FourierModel:
        """Rebuild a model from message fields; the joint map comes from the robot config."""
        names = list(fields['variable_names'])
        if names != list(joint_map.variable_names):
            raise FourierModelError('variable_names', f'{names} do not match the joint map '
                                                      f'{list(joint_map.variable_names)}')
        if list(fields['output_names']) != list(OUTPUT_NAMES):
            raise FourierModelError('output_names', f'expected {list(OUTPUT_NAMES)}, '
                                                    f'got {list(fields["output_names"])}')
        per_output = int(fields['coefficients_per_output'])
        flat = np.asarray(fields['coefficients'], dtype=float)
        if flat.size != per_output * len(OUTPUT_NAMES):
            raise FourierModelError('coefficients', f'expected {per_output * len(OUTPUT_NAMES)} '
                                                    f'values, got {flat.size}')
        return cls(flat.reshape(len(OUTPUT_NAMES), per_output), int(fields['order']),
                   fields['wavelengths'], joint_map, int(fields['version']),
                   str(fields['source']))


# ------------------------------------------------------------------------------------------
# Offline fit

@dataclass(frozen=True)
class FitSettings:
    """Settings of the offline fit.

    ``grid`` points per variable (rotations on [0, 2 pi), extensions over their limits,
    inclusive); ``wavelength_factor`` = extension wavelength / travel; ``holdout``
    random configurations (seeded) measure the error against the mechanics model.
    """

    grid: int = 40
    order: int = 2
    wavelength_factor: float = 2.0
    holdout: int = 500
    seed: int = 0
    chunk: int = 1600

    def __post_init__(self):
        checks = (('grid', self.grid >= 2), ('order', self.order >= 0),
                  ('wavelength_factor', self.wavelength_factor >= 1.0),
                  ('holdout', self.holdout >= 0), ('chunk', self.chunk >= 1))
        for name, ok in checks:
            if not ok:
                raise FourierModelError(name, f'invalid value {getattr(self, name)!r}')
        if 2 * self.order + 1 > self.grid:
            raise FourierModelError('grid', f'{self.grid} points per variable cannot determine '
                                            f'order {self.order} ({2 * self.order + 1} terms)')


@dataclass
class Dataset:
    """Mechanics-model tip poses at model variables (theta = z = 0)."""

    variables: np.ndarray     # (N, m)
    positions: np.ndarray     # (N, 3) m
    directions: np.ndarray    # (N, 3) unit
    success: np.ndarray       # (N,) bool

    def save(self, path: Path) -> None:
        """Write the dataset (npz) atomically."""
        tmp = path.with_name(path.name + f'.tmp{os.getpid()}.npz')
        np.savez(tmp, variables=self.variables, positions=self.positions,
                 directions=self.directions, success=self.success)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> Dataset:
        """Read a dataset written by :meth:`save`."""
        with np.load(path) as f:
            return cls(f['variables'], f['positions'], f['directions'], f['success'])


@dataclass(frozen=True)
class FitErrors:
    """Fourier model vs mechanics model on held-out configurations (mm and degrees)."""

    count: int
    failed_mechanics: int
    rms_position_mm: float
    max_position_mm: float
    rms_direction_deg: float
    max_direction_deg: float

    def format(self) -> str:
        """One human-readable line."""
        return (f'n={self.count} (mechanics failed on {self.failed_mechanics} more): '
                f'position RMS {self.rms_position_mm:.4f} mm, max {self.max_position_mm:.4f} mm; '
                f'direction RMS {self.rms_direction_deg:.4f} deg, '
                f'max {self.max_direction_deg:.4f} deg')


@dataclass
class FitResult:
    """Outcome of :func:`fit_fourier_model` (OptimizeResult-like)."""

    success: bool
    message: str
    model: FourierModel | None
    holdout_errors: FitErrors | None
    training_errors: FitErrors | None
    grid_points: int
    failed_grid_points: int
    dataset_from_cache: bool
    dataset_path: Path | None
    mechanics_seconds: float
    fit_seconds: float
    settings: FitSettings = field(default_factory=FitSettings)


def extension_wavelengths(joint_map: JointMap, factor: float) -> np.ndarray:
    """Wavelengths per model variable: 2 pi for rotations, ``factor`` x travel for extensions."""
    lower, upper = joint_map.variable_bounds()
    lam = np.full(joint_map.n_variables, 2.0 * np.pi)
    for i in range(joint_map.n_rotation_variables, joint_map.n_variables):
        travel = upper[i] - lower[i]
        if not np.isfinite(travel) or travel <= 0:
            raise FourierModelError(f'limits.{joint_map.variable_names[i]}',
                                    f'an extension needs a finite travel > 0, got '
                                    f'[{lower[i]}, {upper[i]}]')
        lam[i] = factor * travel
    return lam


def _bounded_rotation(lower: float, upper: float) -> bool:
    """Return whether a rotation variable has finite limits narrower than a turn."""
    return bool(np.isfinite(lower) and np.isfinite(upper) and upper - lower < 2.0 * np.pi)


def grid_variables(joint_map: JointMap, grid: int) -> np.ndarray:
    """Tensor grid of model variables (grid^m, m), first variable slowest.

    Rotations over [0, 2 pi) (endpoint excluded: periodic), or over their limits (inclusive)
    when those are narrower than a turn; extensions over their limits (inclusive).
    """
    lower, upper = joint_map.variable_bounds()
    axes = []
    for i in range(joint_map.n_variables):
        if i < joint_map.n_rotation_variables and not _bounded_rotation(lower[i], upper[i]):
            axes.append(np.linspace(0.0, 2.0 * np.pi, grid, endpoint=False))
        else:
            axes.append(np.linspace(lower[i], upper[i], grid))
    mesh = np.meshgrid(*axes, indexing='ij')
    return np.stack([m.reshape(-1) for m in mesh], axis=1)


def random_variables(joint_map: JointMap, count: int, seed: int) -> np.ndarray:
    """Return uniform random variables (count, m) of the operating workspace.

    Rotations in [-pi, pi) (or in their limits when narrower than a turn), extensions in
    their limits.
    """
    rng = np.random.default_rng(seed)
    lower, upper = joint_map.variable_bounds()
    out = np.empty((count, joint_map.n_variables))
    for i in range(joint_map.n_variables):
        if i < joint_map.n_rotation_variables and not _bounded_rotation(lower[i], upper[i]):
            out[:, i] = rng.uniform(-np.pi, np.pi, count)
        else:
            out[:, i] = rng.uniform(lower[i], upper[i], count)
    return out


def _dataset_key(source_id: str, joint_map: JointMap, kind: str, spec: Mapping) -> str:
    """Hash of everything a dataset depends on: mechanics identity, joint map, sampling."""
    lower, upper = joint_map.variable_bounds()
    content = {'format': DATASET_FORMAT, 'source': source_id, 'kind': kind, 'spec': dict(spec),
               'lengths': [x.hex() for x in joint_map.tube_lengths],
               'reference_beta': [float(x).hex() for x in joint_map.reference_beta],
               'groups': [list(g) for g in joint_map.translation_groups],
               'bounds': [[float(a).hex(), float(b).hex()]
                          for a, b in zip(lower, upper, strict=True)]}
    text = json.dumps(content, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:24]


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/ctr_models`` or ``~/.cache/ctr_models``."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'ctr_models'


def solve_dataset(mechanics, joint_map: JointMap, variables: np.ndarray, chunk: int,
                  progress: Callable[[int], None] | None = None) -> Dataset:
    """Solve the mechanics model at every row of ``variables`` with ``solve_batch``."""
    count = variables.shape[0]
    positions = np.full((count, 3), np.nan)
    directions = np.full((count, 3), np.nan)
    success = np.zeros(count, dtype=bool)
    for start in range(0, count, chunk):
        stop = min(start + chunk, count)
        betas, alphas = joint_map.variables_to_mechanics_batch(variables[start:stop])
        batch = mechanics.solve_batch(betas, alphas)
        positions[start:stop] = batch.tip_positions
        directions[start:stop] = np.asarray(batch.tip_rotations)[:, :, 2]
        ok = np.asarray(batch.success, dtype=bool)
        ok &= np.all(np.isfinite(positions[start:stop]), axis=1)
        ok &= np.all(np.isfinite(directions[start:stop]), axis=1)
        success[start:stop] = ok
        if progress is not None:
            progress(stop - start)
    return Dataset(variables, positions, directions, success)


def cached_dataset(mechanics, joint_map: JointMap, source_id: str, kind: str, spec: Mapping,
                   variables: np.ndarray, chunk: int, cache_dir: Path | None,
                   progress: Callable[[int], None] | None = None,
                   ) -> tuple[Dataset, bool, Path | None]:
    """Return ``(dataset, from_cache, path)``; solve and store it when not cached."""
    path = None
    if cache_dir is not None:
        key = _dataset_key(source_id, joint_map, kind, spec)
        path = Path(cache_dir) / f'fourier_{kind}_{key}.npz'
        if path.exists():
            try:
                data = Dataset.load(path)
                if np.array_equal(data.variables, variables):
                    if progress is not None:
                        progress(variables.shape[0])
                    return data, True, path
            except (OSError, KeyError, ValueError):
                pass   # a damaged cache file is recomputed and replaced
    data = solve_dataset(mechanics, joint_map, variables, chunk, progress)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        data.save(path)
    return data, False, path


def least_squares_coefficients(data: Dataset, order: int, omegas: np.ndarray) -> np.ndarray:
    """Least-squares coefficients (6, P) of eq 3 on the successful rows of ``data``."""
    ok = data.success
    phi = design_matrix(data.variables[ok], order, omegas)
    targets = np.hstack([data.positions[ok], data.directions[ok]])
    coefficients, *_ = np.linalg.lstsq(phi, targets, rcond=None)
    return np.ascontiguousarray(coefficients.T)


def model_errors(model: FourierModel, data: Dataset) -> FitErrors:
    """Position (mm) and direction-angle (deg) errors of ``model`` on the successful rows."""
    ok = data.success
    count = int(ok.sum())
    if count == 0:
        return FitErrors(0, int(ok.size), math.nan, math.nan, math.nan, math.nan)
    predicted = model.local_outputs(data.variables[ok])
    position_error = np.linalg.norm(predicted[:, :3] - data.positions[ok], axis=1) * 1e3
    d_model = predicted[:, 3:] / np.linalg.norm(predicted[:, 3:], axis=1, keepdims=True)
    d_true = data.directions[ok] / np.linalg.norm(data.directions[ok], axis=1, keepdims=True)
    cross = np.linalg.norm(np.cross(d_model, d_true), axis=1)
    angle = np.degrees(np.arctan2(cross, np.sum(d_model * d_true, axis=1)))
    return FitErrors(count, int(ok.size - count),
                     float(np.sqrt(np.mean(position_error ** 2))), float(position_error.max()),
                     float(np.sqrt(np.mean(angle ** 2))), float(angle.max()))


def fit_fourier_model(mechanics, joint_map: JointMap, settings: FitSettings, source_id: str,
                      cache_dir: Path | None = None, progress: bool = False,
                      metadata: Mapping | None = None) -> FitResult:
    """Fit the eq-3 model to ``mechanics`` on a grid and measure it on held-out configurations.

    ``mechanics`` has ``solve_batch(betas, alphas)`` returning ``tip_positions`` (M, 3),
    ``tip_rotations`` (M, 3, 3) and ``success`` (M,) (see :mod:`ctr_models.mechanics`);
    ``source_id`` identifies it (tube-set content hash and solver settings) for the cache.
    """
    lam = extension_wavelengths(joint_map, settings.wavelength_factor)
    omegas = 2.0 * np.pi / lam
    grid_v = grid_variables(joint_map, settings.grid)
    holdout_v = random_variables(joint_map, settings.holdout, settings.seed)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=grid_v.shape[0] + holdout_v.shape[0], unit='config',
                   desc='mechanics model', smoothing=0.05)
    tick = bar.update if bar is not None else None
    t0 = time.perf_counter()
    try:
        train, from_cache, path = cached_dataset(
            mechanics, joint_map, source_id, 'grid', {'grid': settings.grid}, grid_v,
            settings.chunk, cache_dir, tick)
        holdout, _, _ = cached_dataset(
            mechanics, joint_map, source_id, 'holdout',
            {'count': settings.holdout, 'seed': settings.seed}, holdout_v, settings.chunk,
            cache_dir, tick)
    finally:
        if bar is not None:
            bar.close()
    t1 = time.perf_counter()
    failed = int((~train.success).sum())
    if train.success.sum() < basis_size(settings.order, joint_map.n_variables):
        return FitResult(False, f'mechanics model failed on {failed} of {train.success.size} '
                                f'grid points: too few left to fit', None, None, None,
                         int(train.success.size), failed, from_cache, path, t1 - t0, 0.0,
                         settings)
    coefficients = least_squares_coefficients(train, settings.order, omegas)
    meta = {'grid': settings.grid, 'wavelength_factor': settings.wavelength_factor,
            'source_id': source_id, **dict(metadata or {})}
    model = FourierModel(coefficients, settings.order, lam, joint_map, version=1,
                         source='offline_fit', metadata=meta)
    t2 = time.perf_counter()
    train_err = model_errors(model, train)
    holdout_err = model_errors(model, holdout) if settings.holdout else None
    for name, err in (('training', train_err), ('holdout', holdout_err)):
        if err is not None:
            model.metadata[f'{name}_errors'] = asdict(err)
    return FitResult(True, f'fitted {len(OUTPUT_NAMES)} x {model.n_coefficients} coefficients '
                           f'on {train.success.sum()} grid points', model, holdout_err,
                     train_err, int(train.success.size), failed, from_cache, path,
                     t1 - t0, t2 - t1, settings)


def _source_files_hash(*modules) -> str:
    digest = hashlib.sha256()
    for module in modules:
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()[:16]


def mechanics_source_id(mechanics) -> str:
    """Cache identity of a :class:`ctr_models.mechanics.MechanicsModel`.

    Tube-set content hash, step, tolerance, iteration cap and a hash of the mechanics
    source code, so that a changed model or solver never reuses a stale dataset.
    """
    from ctr_models import _kernels
    from ctr_models import mechanics as mechanics_module
    return (f'mechanics:{mechanics.tubeset.content_hash()}:step={mechanics.step.hex()}'
            f':tol={mechanics.tol.hex()}:max_iterations={mechanics.max_iterations}'
            f':code={_source_files_hash(mechanics_module, _kernels)}')


def fit_from_tubeset(tubeset, joint_map: JointMap, settings: FitSettings, step: float = 1e-3,
                     cache_dir: Path | None = None, progress: bool = False) -> FitResult:
    """Fit against :class:`ctr_models.mechanics.MechanicsModel` of ``tubeset``."""
    from ctr_models.mechanics import MechanicsModel  # heavy; only needed for fitting
    mechanics = MechanicsModel(tubeset, step=step)
    return fit_fourier_model(mechanics, joint_map, settings, mechanics_source_id(mechanics),
                             cache_dir, progress,
                             metadata={'tubeset': tubeset.name, 'step': step,
                                       'tubeset_hash': tubeset.content_hash()})

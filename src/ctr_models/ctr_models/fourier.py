"""Fourier-series kinematic model of a CTR (seed 002, eqs 1-3).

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

This is the module the 1 kHz loop imports; the offline fit to the mechanics model and its
dataset cache are in :mod:`ctr_models.fourier_fit`.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import json
import math
from pathlib import Path

import numba
import numpy as np

from ctr_models.errors import CtrInputError
from ctr_models.joints import JointMap

OUTPUT_NAMES = ('x', 'y', 'z', 'dx', 'dy', 'dz')
DATASET_FORMAT = 1   # bump when the dataset layout or its generation changes
MODEL_FORMAT = 1


class FourierModelError(CtrInputError):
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

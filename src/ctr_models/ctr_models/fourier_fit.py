"""The offline fit of the Fourier model (seed 002, eqs 1-3) to the mechanics model.

The mechanics model is solved on a tensor grid of the model's variables (rotations on
[0, 2 pi) without the end point, extensions over their limits inclusive), the
coefficients of all six outputs come from one linear least-squares problem, and random
held-out configurations measure the fit's error. Datasets (grid and held-out) are cached
as ``.npz`` keyed by a hash of everything that determines them. Kept apart from
:mod:`ctr_models.fourier`, which the 1 kHz loop imports.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
import hashlib
import json
import math
import os
from pathlib import Path
import time

import numpy as np

from ctr_models.fourier import (
    DATASET_FORMAT,
    OUTPUT_NAMES,
    FourierModel,
    FourierModelError,
    basis_size,
    design_matrix,
)
from ctr_models.joints import JointMap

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

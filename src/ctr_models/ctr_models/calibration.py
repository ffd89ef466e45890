"""Kinematic calibration of a tube set from tracked tip positions (no ROS imports).

A real robot's tubes differ from their design: shape-setting leaves the precurvature a few
per cent off, wall-thickness tolerance the stiffness. :func:`calibrate` identifies a few
**scale factors** of a nominal tube set from pairs (joint vector, measured tip position in
the robot base frame ``ctr_base``, m) by nonlinear least squares
(``scipy.optimize.least_squares``, trust-region reflective, bounded scales) on the unloaded
mechanics model (:class:`ctr_models.mechanics.MechanicsModel`): the residual is measured
minus modelled tip, 3 components per sample; the Jacobian is a forward difference whose
solves are warm-started from the solution at the current scales (seed 002: 3.7 evaluations
of the shooting residual per solve instead of a cold start's 8.9).

Parameters (a name per scale; tubes and sections counted from 1, tube 1 outermost, sections
proximal to distal as the tube-set file lists them, transmissions included):

* ``tube<k>.precurvature`` -- every section of tube k: both precurvature components
  (u_x*, u_y*) times the scale;
* ``tube<k>.section<j>.precurvature`` -- section j of tube k only (seed 002: tube 3's curved
  Table I section 2 is ``tube3.section3``; its transmission is section 1, its straight Table
  I section 1 is section 2). A section scale and its tube's scale cannot both be selected;
  a section or tube without precurvature has nothing to scale and is refused;
* ``tube<k>.stiffness`` -- bending and torsional stiffness EI_k and GJ_k together (an error
  of Young's modulus or of the wall's second moment of area; the GJ/EI ratio stays).

Identifiability. The unloaded shape depends on stiffnesses only through their ratios
(scaling every EI and GJ together leaves eqs 5-6 unchanged), so the stiffness scales of
**all** tubes together are not identifiable and are refused: at least one tube's stiffness
stays fixed as the reference (the others are identified relative to it; seed 002: tube 3's
0.286 relative stiffness is ``tube3.stiffness`` with tubes 1-2 fixed). Other selections
are identifiable in principle but may be poorly determined by the data; the result gives
the Jacobian's condition number, the parameters' standard errors and correlations
(covariance ``s^2 (J^T J)^-1`` with ``s^2`` the residual variance per component; with a
robust loss an approximation), and refuses (status ``SINGULAR``) a Jacobian whose condition
number exceeds :data:`MAX_CONDITION`.

Data: joints in the joint map's order (seed 002: ``tube1_rotation, tube2_rotation,
tube3_rotation, outer_translation, tube3_translation``, rad and m) and tip positions in
``ctr_base`` (m), i.e. tracker samples already mapped through the registration
(:mod:`ctr_models.registration`); a registration error is a model error the scales will
try to absorb. Files (:func:`load_measurements`): CSV with a header row naming the columns
``q1 .. qN, x, y, z`` (any order; other columns, e.g. a time stamp, are ignored; lines
starting with ``#`` are comments), or NPZ holding the same names as 1-D arrays.

:func:`simulate_measurements` makes such a data set from a "true" tube set at random
joint configurations inside the joint map's limits (rotations without limits over a full
turn) with Gaussian tracker noise per axis, so the procedure can be seen to work without
hardware (``ctr-models calibrate --simulate N --true-tubes FILE``).
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, replace
import math
from pathlib import Path
import re
import textwrap
import time
from typing import Any

import numpy as np
from scipy.optimize import least_squares
import yaml

from ctr_models.errors import CtrInputError
from ctr_models.joints import SEED002_OPERATING_LIMITS, JointMap, seed002_joint_map
from ctr_models.mechanics import MechanicsModel, MechanicsResult
from ctr_models.results import SolverResult, SolverStatus
from ctr_models.tubeset import TubeSet

__all__ = ['MAX_CONDITION', 'MAX_CORRELATION', 'CalibrationError', 'CalibrationResult',
           'ScaleParameter', 'TipMeasurements', 'all_parameters', 'apply_scales', 'calibrate',
           'default_joint_map', 'load_measurements', 'model_tip_positions',
           'parse_parameters', 'save_measurements', 'scales_between', 'simulate_measurements']

#: A Jacobian (columns = d tip / d scale) more ill-conditioned than this is refused.
MAX_CONDITION = 1e6
#: Pairs of parameters correlated beyond this are named in the result's message.
MAX_CORRELATION = 0.95
#: Residual (m, per component) given to a sample whose mechanics solve fails at trial scales,
#: so that the trust region rejects the step.
_FAILED_RESIDUAL = 1.0
#: Forward-difference step of the Jacobian (scales are of order 1).
_DIFF_STEP = 1e-5
_LOSSES = ('linear', 'soft_l1', 'huber', 'cauchy', 'arctan')
_NAME = re.compile(r'^tube(\d+)(?:\.section(\d+))?\.(precurvature|stiffness)$')


class CalibrationError(CtrInputError):
    """Invalid calibration input; ``field`` names the culprit."""

    def __init__(self, field: str, reason: str):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason


# --------------------------------------------------------------------------------------------
# Parameters

@dataclass(frozen=True)
class ScaleParameter:
    """One scale factor: ``tube`` and ``section`` are 0-based indices (section None = all)."""

    name: str
    kind: str                 # 'precurvature' or 'stiffness'
    tube: int
    section: int | None = None


def parse_parameters(tubeset: TubeSet, names) -> tuple[ScaleParameter, ...]:
    """Validate parameter names against ``tubeset`` (see the module docstring)."""
    if isinstance(names, str):
        names = [part.strip() for part in names.split(',') if part.strip()]
    names = list(names)
    if not names:
        raise CalibrationError('parameters', 'select at least one parameter, e.g. '
                               + ', '.join(all_parameters(tubeset)))
    out: list[ScaleParameter] = []
    for name in names:
        match = _NAME.match(str(name))
        if match is None:
            raise CalibrationError('parameters', f'unknown parameter {name!r}: expected '
                                   f'tube<k>.precurvature, tube<k>.section<j>.precurvature or '
                                   f'tube<k>.stiffness (k, j counted from 1)')
        tube, section, kind = int(match[1]) - 1, match[2], match[3]
        if not 0 <= tube < tubeset.n_tubes:
            raise CalibrationError('parameters', f'{name}: the tube set has tubes 1 to '
                                   f'{tubeset.n_tubes}')
        sections = tubeset.tubes[tube].sections
        if section is not None:
            if kind == 'stiffness':
                raise CalibrationError('parameters', f'{name}: stiffness is per tube '
                                       f'(tube{tube + 1}.stiffness)')
            section = int(section) - 1
            if not 0 <= section < len(sections):
                raise CalibrationError('parameters', f'{name}: tube {tube + 1} has sections '
                                       f'1 to {len(sections)}')
        if kind == 'precurvature':
            chosen = sections if section is None else (sections[section],)
            if not any(any(value != 0.0 for value in s.precurvature) for s in chosen):
                raise CalibrationError('parameters', f'{name}: no precurvature there to scale '
                                       f'(not identifiable)')
        out.append(ScaleParameter(str(name), kind, tube, section))
    seen = [p.name for p in out]
    for index, name in enumerate(seen):
        if seen.index(name) != index:
            raise CalibrationError('parameters', f'{name}: selected twice')
    for p in out:
        if p.kind == 'precurvature' and p.section is not None and any(
                q.kind == 'precurvature' and q.tube == p.tube and q.section is None
                for q in out):
            raise CalibrationError('parameters', f'{p.name}: overlaps tube{p.tube + 1}.'
                                   f'precurvature; select one of the two')
    stiff = {p.tube for p in out if p.kind == 'stiffness'}
    if len(stiff) == tubeset.n_tubes:
        raise CalibrationError('parameters', 'the stiffnesses of all tubes cannot be '
                               'identified together: only their ratios shape an unloaded '
                               'robot; leave one tube\'s stiffness out as the reference')
    return tuple(out)


def all_parameters(tubeset: TubeSet) -> list[str]:
    """Return the largest selection: each curved tube's precurvature, each stiffness but tube 1's.

    Identifiable in principle, not necessarily well determined: for seed 002, whose tubes
    1 and 2 are of one design and translate together, ``tube2.stiffness`` correlates at
    0.997 with the precurvature scales of tubes 1 and 2 (docs/seed000_shape_estimator.md).
    """
    names = [f'tube{k + 1}.precurvature' for k, tube in enumerate(tubeset.tubes)
             if any(any(v != 0.0 for v in s.precurvature) for s in tube.sections)]
    names += [f'tube{k + 1}.stiffness' for k in range(1, tubeset.n_tubes)]
    return names


def _as_parameters(tubeset: TubeSet, parameters) -> tuple[ScaleParameter, ...]:
    parameters = [parameters] if isinstance(parameters, ScaleParameter) else parameters
    if isinstance(parameters, str) or any(not isinstance(p, ScaleParameter)
                                           for p in parameters):
        return parse_parameters(tubeset, parameters)
    return tuple(parameters)


def apply_scales(tubeset: TubeSet, parameters, scales, name: str | None = None) -> TubeSet:
    """Return ``tubeset`` with the scale factors applied (names or ScaleParameters)."""
    parameters = _as_parameters(tubeset, parameters)
    scales = np.asarray(scales, dtype=float).reshape(-1)
    if scales.size != len(parameters):
        raise CalibrationError('scales', f'expected {len(parameters)} values, got {scales.size}')
    if not np.all(np.isfinite(scales)) or np.any(scales <= 0.0):
        raise CalibrationError('scales', f'must be finite and > 0, got {scales.tolist()}')
    tubes = []
    for k, tube in enumerate(tubeset.tubes):
        stiffness = 1.0
        curvature = np.ones(len(tube.sections))
        for p, scale in zip(parameters, scales):
            if p.tube != k:
                continue
            if p.kind == 'stiffness':
                stiffness *= scale
            elif p.section is None:
                curvature *= scale
            else:
                curvature[p.section] *= scale
        sections = tuple(replace(s, precurvature=(s.precurvature[0] * c, s.precurvature[1] * c))
                         for s, c in zip(tube.sections, curvature))
        tubes.append(replace(tube, bending_stiffness=tube.bending_stiffness * stiffness,
                             torsional_stiffness=tube.torsional_stiffness * stiffness,
                             sections=sections))
    return TubeSet(name=name or tubeset.name, tubes=tuple(tubes))


def scales_between(nominal: TubeSet, other: TubeSet, parameters) -> np.ndarray:
    """Return the scale factors that turn ``nominal`` into ``other`` (NaN where none does).

    A precurvature scale exists where every scaled component is the same multiple of the
    nominal's (within 1e-9 relative); a stiffness scale where EI and GJ scale alike.
    """
    parameters = _as_parameters(nominal, parameters)
    out = np.full(len(parameters), np.nan)
    if other.n_tubes != nominal.n_tubes:
        return out
    for index, p in enumerate(parameters):
        a, b = nominal.tubes[p.tube], other.tubes[p.tube]
        if p.kind == 'stiffness':
            ratios = [b.bending_stiffness / a.bending_stiffness,
                      b.torsional_stiffness / a.torsional_stiffness]
        else:
            if len(a.sections) != len(b.sections):
                continue
            chosen = range(len(a.sections)) if p.section is None else (p.section,)
            ratios = [vb / va for k in chosen
                      for va, vb in zip(a.sections[k].precurvature, b.sections[k].precurvature)
                      if va != 0.0]
        if ratios and max(ratios) - min(ratios) <= 1e-9 * abs(ratios[0]):
            out[index] = ratios[0]
    return out


# --------------------------------------------------------------------------------------------
# Data

@dataclass(frozen=True)
class TipMeasurements:
    """Joint vectors (M, N) and measured tip positions in ``ctr_base`` (M, 3), m.

    ``true_tip_positions`` (noise-free, simulation only) is not written to files.
    """

    joints: np.ndarray
    tip_positions: np.ndarray
    true_tip_positions: np.ndarray | None = None

    @property
    def count(self) -> int:
        """Number of samples."""
        return int(self.joints.shape[0])


def _columns(n_joints: int) -> list[str]:
    return [f'q{k + 1}' for k in range(n_joints)] + ['x', 'y', 'z']


def save_measurements(path, data: TipMeasurements) -> None:
    """Write ``data`` as CSV (``.csv``) or NPZ (``.npz``) in the :func:`load_measurements` form."""
    path = Path(path)
    names = _columns(data.joints.shape[1])
    table = np.column_stack([data.joints, data.tip_positions])
    if path.suffix == '.npz':
        np.savez(path, **{name: table[:, k] for k, name in enumerate(names)})
    elif path.suffix == '.csv':
        with path.open('w', encoding='utf-8', newline='') as stream:
            stream.write('# joints (rad, m) in the joint map\'s order; tip x, y, z in '
                         'ctr_base (m)\n')
            writer = csv.writer(stream)
            writer.writerow(names)
            writer.writerows([[repr(float(v)) for v in row] for row in table])
    else:
        raise CalibrationError('path', f'{path}: the data file must end in .csv or .npz')


def load_measurements(path, n_joints: int) -> TipMeasurements:
    """Read a CSV or NPZ data file with columns ``q1 .. q<n_joints>, x, y, z`` (see above)."""
    path = Path(path)
    names = _columns(n_joints)
    where = str(path)
    if path.suffix == '.npz':
        try:
            with np.load(path, allow_pickle=False) as archive:
                missing = [name for name in names if name not in archive.files]
                if missing:
                    raise CalibrationError(f'{where}:{missing[0]}', f'missing array (needs '
                                           f'{", ".join(names)})')
                columns = []
                for name in names:
                    column = np.asarray(archive[name])
                    if column.ndim != 1 or not np.issubdtype(column.dtype, np.number):
                        raise CalibrationError(f'{where}:{name}', f'must be a 1-D numeric '
                                               f'array, got {column.dtype} {column.shape}')
                    columns.append(column.astype(float))
        except (OSError, ValueError) as error:
            if isinstance(error, CalibrationError):
                raise
            raise CalibrationError(where, f'cannot read NPZ file: {error}') from None
        lengths = {column.size for column in columns}
        if len(lengths) != 1:
            raise CalibrationError(where, f'the arrays {names} differ in length')
        table = np.column_stack(columns)
    elif path.suffix == '.csv':
        table = _read_csv(path, names)
    else:
        raise CalibrationError(where, 'the data file must end in .csv or .npz')
    return TipMeasurements(joints=table[:, :n_joints], tip_positions=table[:, n_joints:])


def _read_csv(path: Path, names: list[str]) -> np.ndarray:
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as error:
        raise CalibrationError(str(path), f'cannot read: {error.strerror}') from None
    rows = [(number, row) for number, row in
            enumerate(csv.reader(text.splitlines()), start=1)
            if row and not row[0].lstrip().startswith('#')]
    if not rows:
        raise CalibrationError(str(path), f'no header row (needs {", ".join(names)})')
    line, header = rows[0]
    header = [cell.strip() for cell in header]
    missing = [name for name in names if name not in header]
    if missing:
        raise CalibrationError(f'{path}:{line}', f'header lacks column {missing[0]!r} (needs '
                               f'{", ".join(names)}; got {", ".join(header)})')
    index = [header.index(name) for name in names]
    table = np.empty((len(rows) - 1, len(names)))
    for r, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise CalibrationError(f'{path}:{line}', f'{len(row)} values, the header has '
                                   f'{len(header)}')
        for c, k in enumerate(index):
            try:
                table[r, c] = float(row[k])
            except ValueError:
                raise CalibrationError(f'{path}:{line}:{names[c]}', f'not a number: '
                                       f'{row[k]!r}') from None
    return table


def default_joint_map(tubeset: TubeSet) -> JointMap:
    """Return seed 002's joint map with its operating limits (three tubes), else one per tube."""
    if tubeset.n_tubes == 3:
        return seed002_joint_map(tubeset, SEED002_OPERATING_LIMITS)
    return JointMap.from_tubeset(tubeset)


def _sample_joints(joint_map: JointMap, count: int, rng: np.random.Generator) -> np.ndarray:
    lower, upper = joint_map.coordinate_bounds()
    rotation = np.array([name == 'theta' or name.startswith('alpha_')
                         for name in joint_map.coordinate_names])
    for k, name in enumerate(joint_map.coordinate_names):
        if not (math.isfinite(lower[k]) and math.isfinite(upper[k])):
            if not rotation[k]:
                raise CalibrationError(f'joint_map.limits.{name}', 'needs finite limits to '
                                       'sample configurations')
            lower[k], upper[k] = -math.pi, math.pi    # an unbounded rotation: a full turn
    u = rng.uniform(lower, upper, size=(count, lower.size))
    inverse = joint_map.joints_from_coordinates_matrix
    return (u - joint_map.coordinates_from_joints_offset) @ inverse.T


def model_tip_positions(tubeset: TubeSet, joints, joint_map: JointMap | None = None,
                        step: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Return the unloaded mechanics model's tips in ``ctr_base`` (M, 3) and success (M,).

    Cold starts in parallel (``MechanicsModel.solve_batch``); the insertion ``z`` of the
    joint map translates the model's frame along z, as in the simulated robot.
    """
    joint_map = joint_map or default_joint_map(tubeset)
    q = _joint_array(joints, joint_map)
    betas, alphas, insertion = _mechanics_configurations(q, joint_map)
    batch = MechanicsModel(tubeset, step=step).solve_batch(betas, alphas)
    tips = batch.tip_positions.copy()
    tips[:, 2] += insertion
    return tips, batch.success.copy()


def simulate_measurements(true_tubeset: TubeSet, count: int, noise: float = 5e-4,
                          seed: int = 0, joint_map: JointMap | None = None,
                          step: float = 1e-3) -> TipMeasurements:
    """Return the tips of ``true_tubeset`` at ``count`` random configurations plus noise.

    Configurations are uniform in the joint map's coordinate limits (default
    :func:`default_joint_map`: seed 002's operating limits; unbounded rotations over a full
    turn); ``noise`` (m) is the Gaussian tracker noise per axis (seed 002's tracker: 0.5 mm).
    A configuration whose solve fails is replaced by a fresh draw. Deterministic for a seed.
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise CalibrationError('count', f'must be an integer >= 1, got {count!r}')
    if not (isinstance(noise, (int, float)) and math.isfinite(noise) and noise >= 0):
        raise CalibrationError('noise', f'must be a finite number >= 0 (m), got {noise!r}')
    joint_map = joint_map or default_joint_map(true_tubeset)
    rng = np.random.default_rng(seed)
    joints = np.empty((0, joint_map.n_joints))
    tips = np.empty((0, 3))
    for _ in range(10):
        candidates = _sample_joints(joint_map, count - joints.shape[0], rng)
        solved, ok = model_tip_positions(true_tubeset, candidates, joint_map, step)
        joints = np.vstack([joints, candidates[ok]])
        tips = np.vstack([tips, solved[ok]])
        if joints.shape[0] == count:
            break
    else:
        raise CalibrationError('true_tubeset', 'the mechanics model fails at most '
                               'configurations of the joint map\'s limits')
    measured = tips + rng.normal(scale=noise, size=tips.shape) if noise > 0 else tips.copy()
    return TipMeasurements(joints=joints, tip_positions=measured, true_tip_positions=tips)


def _joint_array(joints, joint_map: JointMap, field: str = 'joints') -> np.ndarray:
    try:
        q = np.asarray(joints, dtype=float)
    except (TypeError, ValueError):
        raise CalibrationError(field, f'must be an (M, {joint_map.n_joints}) array of '
                               f'numbers') from None
    if q.ndim != 2 or q.shape[1] != joint_map.n_joints:
        raise CalibrationError(field, f'expected shape (M, {joint_map.n_joints}) (joints '
                               f'{", ".join(joint_map.joint_names)}), got {q.shape}')
    bad = np.argwhere(~np.isfinite(q))
    if bad.size:
        row, col = bad[0]
        raise CalibrationError(f'{field}[{row}, {col}]', f'must be finite, got {q[row, col]!r}')
    return q


def _mechanics_configurations(q: np.ndarray, joint_map: JointMap):
    n = joint_map.n_tubes
    carriages = q[:, n:]
    betas = joint_map.reference_beta + (carriages - carriages[:, :1])[:, joint_map.group_of_tube]
    alphas = q[:, :n].copy()
    return np.ascontiguousarray(betas), np.ascontiguousarray(alphas), carriages[:, 0].copy()


# --------------------------------------------------------------------------------------------
# Calibration

@dataclass(slots=True)
class CalibrationResult(SolverResult):
    """Identified scale factors (:class:`ctr_models.results.SolverResult` vocabulary).

    ``nit`` counts Jacobian evaluations (one per accepted trust-region step, plus the
    first), ``nfev`` residual evaluations over all samples, forward differences included
    (each is one mechanics solve per sample; ``solves`` counts those). Tip residual figures
    are 3-D distances |measured - model| in m: ``rms_before`` with the nominal tubes,
    ``rms_after`` calibrated (with tracker noise sigma per axis the floor is sqrt(3) sigma);
    ``sigma`` is the residual's standard deviation per component after the fit.
    """

    success: bool
    status: SolverStatus
    message: str
    nit: int
    nfev: int
    parameters: tuple[str, ...]
    scales: np.ndarray
    standard_errors: np.ndarray
    correlation: np.ndarray
    condition_number: float
    rms_before: float
    rms_after: float
    median_after: float
    max_after: float
    sigma: float
    samples: int
    excluded_samples: tuple[int, ...]
    at_bounds: tuple[str, ...]
    solves: int
    seconds: float
    step: float
    loss: str
    nominal: TubeSet

    def calibrated_tubeset(self, name: str | None = None) -> TubeSet:
        """Return the nominal tube set with the identified scales applied."""
        return apply_scales(self.nominal,
                            parse_parameters(self.nominal, self.parameters), self.scales,
                            name=name or f'{self.nominal.name}_calibrated')

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready figures (lengths in mm)."""
        return {**self.summary(),
                'parameters': list(self.parameters), 'scales': self.scales.tolist(),
                'standard_errors': self.standard_errors.tolist(),
                'correlation': self.correlation.tolist(),
                'condition_number': self.condition_number,
                'rms_before_mm': 1e3 * self.rms_before, 'rms_after_mm': 1e3 * self.rms_after,
                'median_after_mm': 1e3 * self.median_after,
                'max_after_mm': 1e3 * self.max_after, 'sigma_mm': 1e3 * self.sigma,
                'samples': self.samples, 'excluded_samples': list(self.excluded_samples),
                'at_bounds': list(self.at_bounds), 'solves': self.solves,
                'seconds': self.seconds, 'step': self.step, 'loss': self.loss}

    def yaml_text(self, command: str | None = None, data: str | None = None,
                  nominal_file: str | None = None) -> str:
        """Return the calibrated tube set as YAML with a header saying where it came from."""
        tubeset = self.calibrated_tubeset()
        width = max(len(name) for name in self.parameters)
        lines = [f'# Calibrated tube set: {self.nominal.name} with {len(self.parameters)} '
                 f'scale factors identified by',
                 f'# ctr_models.calibration (nonlinear least squares, loss {self.loss}, on '
                 f'{self.samples} tracked tip positions;',
                 f'# mechanics model step {self.step:g} m). Generated file: do not edit by '
                 f'hand, run the command again.',
                 f'# Nominal tube set: {nominal_file or self.nominal.name} (content hash '
                 f'{self.nominal.content_hash()[:16]})']
        if data:
            lines += textwrap.wrap(f'Data: {data}', 97, initial_indent='# ',
                                   subsequent_indent='#   ')
        if command:     # one line, to copy
            lines.append(f'# Command: {command}')
        lines.append('# Identified scales (1 sigma standard errors from the residual and '
                     'J^T J):')
        lines += [f'#   {name:<{width}}  {scale:.5f} +- {error:.5f}'
                  for name, scale, error in zip(self.parameters, self.scales,
                                                self.standard_errors)]
        lines += [f'# Tip residual RMS (3-D): {1e3 * self.rms_before:.3f} mm with the nominal '
                  f'tubes, {1e3 * self.rms_after:.3f} mm calibrated;',
                  f'# condition number of the Jacobian {self.condition_number:.1f}. Stiffness '
                  f'scales are EI and GJ together.',
                  '# Everything else (lengths, diameters, transmissions) is the nominal '
                  'file\'s.']
        data_dict = tubeset.to_dict()
        description = (f'{self.nominal.name} calibrated: '
                       + ', '.join(f'{n} x{s:.4f}' for n, s in zip(self.parameters,
                                                                    self.scales)))
        body = {'name': data_dict['name'], 'description': description,
                'tubes': data_dict['tubes']}
        text = yaml.safe_dump(body, sort_keys=False, default_flow_style=None, width=99)
        return '\n'.join(lines) + '\n' + text

    def write_tubeset(self, path, command: str | None = None, data: str | None = None,
                      nominal_file: str | None = None) -> Path:
        """Write :meth:`yaml_text` to ``path``; return the path."""
        path = Path(path)
        path.write_text(self.yaml_text(command, data, nominal_file), encoding='utf-8')
        return path


class _Problem:
    """Residuals and forward-difference Jacobian with warm-started mechanics solves."""

    def __init__(self, nominal, parameters, betas, alphas, insertion, measured, step):
        self.nominal = nominal
        self.parameters = parameters
        self.betas, self.alphas = betas, alphas
        self.insertion = insertion
        self.measured = measured
        self.step = step
        self.active = np.arange(betas.shape[0])
        self.warm: list[MechanicsResult | None] = [None] * betas.shape[0]
        self.last_x: np.ndarray | None = None
        self.last: tuple[np.ndarray, np.ndarray] | None = None
        self.lower = self.upper = None
        self.nfev = 0
        self.njev = 0
        self.solves = 0

    def tips(self, x, warm) -> tuple[np.ndarray, np.ndarray, list]:
        model = MechanicsModel(apply_scales(self.nominal, self.parameters, x), step=self.step)
        tips = np.full((self.active.size, 3), np.nan)
        ok = np.zeros(self.active.size, dtype=bool)
        results = []
        for row, k in enumerate(self.active):
            result = model.solve(self.betas[k], self.alphas[k], warm_start=warm[k])
            self.solves += 1
            if not result.success and warm[k] is not None:
                result = model.solve(self.betas[k], self.alphas[k])
                self.solves += 1
            if result.success:
                tips[row] = result.tip_position
                tips[row, 2] += self.insertion[k]
                ok[row] = True
            results.append(result if result.success else None)
        self.nfev += 1
        return tips, ok, results

    def _update_warm(self, results):
        for k, result in zip(self.active, results):
            if result is not None:
                self.warm[k] = result

    def evaluate(self, x) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        if self.last_x is not None and np.array_equal(x, self.last_x):
            return self.last
        tips, ok, results = self.tips(x, self.warm)
        self._update_warm(results)
        self.last_x, self.last = x.copy(), (tips, ok)
        return tips, ok

    def fun(self, x) -> np.ndarray:
        tips, ok = self.evaluate(x)
        residual = self.measured[self.active] - tips
        residual[~ok] = _FAILED_RESIDUAL
        return residual.ravel()

    def jac(self, x) -> np.ndarray:
        tips, ok = self.evaluate(x)
        base_warm = list(self.warm)
        self.njev += 1
        columns = []
        for j in range(x.size):
            h = _DIFF_STEP * max(1.0, abs(x[j]))
            if x[j] + h > self.upper[j]:
                h = -h
            shifted = x.copy()
            shifted[j] += h
            moved, moved_ok, _ = self.tips(shifted, base_warm)
            column = -(moved - tips) / h      # residual = measured - model
            column[~(ok & moved_ok)] = 0.0
            columns.append(column.ravel())
        return np.column_stack(columns)


def _check_options(step, loss, f_scale, bounds, max_nfev):
    for name, value in (('step', step), ('f_scale', f_scale)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
                or not math.isfinite(value) or value <= 0:
            raise CalibrationError(name, f'must be a finite number > 0, got {value!r}')
    if loss not in _LOSSES:
        raise CalibrationError('loss', f'must be one of {", ".join(_LOSSES)}, got {loss!r}')
    try:
        lower, upper = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise CalibrationError('bounds', f'expected (lower, upper), got {bounds!r}') from None
    if not (0.0 < lower < 1.0 < upper and math.isfinite(upper)):
        raise CalibrationError('bounds', f'need 0 < lower < 1 < upper < inf, got {bounds!r}')
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, (int, np.integer)) \
            or max_nfev < 1:
        raise CalibrationError('max_nfev', f'must be an integer >= 1, got {max_nfev!r}')
    return lower, upper


def calibrate(tubeset: TubeSet, joints, tip_positions, parameters,
              joint_map: JointMap | None = None, step: float = 1e-3, loss: str = 'linear',
              f_scale: float = 1.5e-3, bounds=(0.5, 2.0), max_nfev: int = 50,
              x0=None) -> CalibrationResult:
    """Identify scale factors of ``tubeset`` from tracked tips (see the module docstring).

    ``joints`` (M, N) in the joint map's order (default :func:`default_joint_map`),
    ``tip_positions`` (M, 3) measured in ``ctr_base`` (m); ``parameters`` names (a list or
    a comma-separated string); ``step`` the mechanics integration step (m); ``loss`` and
    ``f_scale`` (m, the residual size where a robust loss starts to discount) as in
    ``scipy.optimize.least_squares``; ``bounds`` on every scale; ``max_nfev`` caps the
    trust-region's residual evaluations; ``x0`` the initial scales (default 1).
    Bad input raises :class:`CalibrationError` naming the field; a fit that does not
    converge is reported in the result.
    """
    started = time.perf_counter()
    if not isinstance(tubeset, TubeSet):
        raise CalibrationError('tubeset', f'expected a TubeSet, got {type(tubeset).__name__}')
    params = parse_parameters(tubeset, parameters)
    lower, upper = _check_options(step, loss, f_scale, bounds, max_nfev)
    joint_map = joint_map or default_joint_map(tubeset)
    if joint_map.n_tubes != tubeset.n_tubes or \
            np.abs(joint_map.tube_lengths - tubeset.lengths()).max() > 1e-12:
        raise CalibrationError('joint_map', 'its tube lengths differ from the tube set\'s')
    q = _joint_array(joints, joint_map)
    try:
        measured = np.asarray(tip_positions, dtype=float)
    except (TypeError, ValueError):
        raise CalibrationError('tip_positions', 'must be an (M, 3) array of numbers') from None
    if measured.ndim != 2 or measured.shape[1] != 3:
        raise CalibrationError('tip_positions', f'expected shape (M, 3), got {measured.shape}')
    if measured.shape[0] != q.shape[0]:
        raise CalibrationError('tip_positions', f'{measured.shape[0]} rows, but joints has '
                               f'{q.shape[0]}')
    bad = np.argwhere(~np.isfinite(measured))
    if bad.size:
        row, col = bad[0]
        raise CalibrationError(f'tip_positions[{row}, {col}]',
                               f'must be finite, got {measured[row, col]!r}')
    minimum = max(10, 3 * len(params))
    if q.shape[0] < minimum:
        raise CalibrationError('joints', f'{q.shape[0]} samples are too few to identify '
                               f'{len(params)} parameters: need at least {minimum}')
    if x0 is None:
        x0 = np.ones(len(params))
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size != len(params) or not np.all((x0 > lower) & (x0 < upper)):
        raise CalibrationError('x0', f'need {len(params)} values inside the bounds '
                               f'({lower}, {upper}), got {x0.tolist()}')
    betas, alphas, insertion = _mechanics_configurations(q, joint_map)
    checker = MechanicsModel(tubeset, step=step)
    for k in range(q.shape[0]):
        try:
            checker._check_configuration(betas[k], alphas[k], where=f'[{k}]')
        except CtrInputError as error:
            raise CalibrationError(f'joints[{k}]', f'not a valid configuration of the '
                                   f'tubes: {error}') from None
    problem = _Problem(tubeset, params, betas, alphas, insertion, measured, float(step))
    problem.lower, problem.upper = np.full(x0.size, lower), np.full(x0.size, upper)
    start_tips, start_ok = problem.evaluate(np.ones(len(params)))
    excluded = tuple(int(k) for k in np.flatnonzero(~start_ok))
    problem.active = np.flatnonzero(start_ok)
    if problem.active.size < minimum:
        raise CalibrationError('joints', f'the mechanics model fails at {len(excluded)} of '
                               f'{q.shape[0]} samples with the nominal tubes; '
                               f'{problem.active.size} are too few')
    before = np.linalg.norm(measured[start_ok] - start_tips[start_ok], axis=1)
    problem.last_x = problem.last = None
    fit = least_squares(problem.fun, x0, jac=problem.jac, bounds=(lower, upper),
                        method='trf', loss=loss, f_scale=float(f_scale), x_scale=1.0,
                        max_nfev=max_nfev)
    tips, ok = problem.evaluate(fit.x)
    residual = (measured[problem.active] - tips)[ok]
    after = np.linalg.norm(residual, axis=1) if ok.any() else np.full(1, np.inf)
    dof = max(residual.size - len(params), 1)
    jac = fit.jac
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    sigma2 = (float(np.sum(residual ** 2)) if loss == 'linear' else 2.0 * fit.cost) / dof
    if math.isfinite(condition):
        covariance = (vt.T / sv ** 2) @ vt * sigma2
        errors = np.sqrt(np.diag(covariance))
        correlation = covariance / np.outer(errors, errors)
    else:
        errors = np.full(len(params), np.inf)
        correlation = np.full((len(params), len(params)), np.nan)
    at_bounds = tuple(p.name for p, flag in zip(params, fit.active_mask) if flag != 0)
    names = tuple(p.name for p in params)
    if not ok.all():
        status = SolverStatus.NUMERICAL_FAILURE
        message = (f'the mechanics model fails at {int((~ok).sum())} samples at the '
                   f'identified scales')
    elif condition > MAX_CONDITION:
        status = SolverStatus.SINGULAR
        message = (f'the parameters are not identifiable from these data: condition number '
                   f'of the Jacobian {condition:.3g} > {MAX_CONDITION:.0g}')
    elif at_bounds:
        status = SolverStatus.STALLED
        message = (f'{", ".join(at_bounds)} reached the bounds ({lower}, {upper}): the '
                   f'scales cannot explain the data')
    elif fit.status == 0:
        status = SolverStatus.ITERATION_LIMIT
        message = f'no convergence within {max_nfev} residual evaluations'
    else:
        status = SolverStatus.CONVERGED
        message = (f'converged ({fit.message.rstrip(".")}): tip residual RMS '
                   f'{1e3 * math.sqrt(np.mean(before ** 2)):.3f} -> '
                   f'{1e3 * math.sqrt(np.mean(after ** 2)):.3f} mm over {problem.active.size} '
                   f'samples')
    if status == SolverStatus.CONVERGED:
        pairs = [(names[i], names[j], correlation[i, j]) for i in range(len(names))
                 for j in range(i + 1, len(names)) if abs(correlation[i, j]) > MAX_CORRELATION]
        if pairs:
            message += '; poorly separable: ' + ', '.join(
                f'{a} and {b} (correlation {r:+.3f})' for a, b, r in pairs)
    if excluded:
        message += (f'; {len(excluded)} samples left out (the nominal tubes\' solve failed '
                    f'there)')
    return CalibrationResult(
        success=status == SolverStatus.CONVERGED, status=status, message=message,
        nit=problem.njev, nfev=problem.nfev, parameters=names, scales=fit.x.copy(),
        standard_errors=errors, correlation=correlation, condition_number=condition,
        rms_before=float(math.sqrt(np.mean(before ** 2))),
        rms_after=float(math.sqrt(np.mean(after ** 2))),
        median_after=float(np.median(after)), max_after=float(after.max()),
        sigma=float(math.sqrt(sigma2)), samples=int(problem.active.size),
        excluded_samples=excluded, at_bounds=at_bounds, solves=problem.solves,
        seconds=time.perf_counter() - started, step=float(step), loss=loss, nominal=tubeset)

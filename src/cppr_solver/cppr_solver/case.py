"""CPPR case descriptions: tubes, segments and model settings, loaded from YAML and validated.

Numbering follows seed 001: tube 1 is the outermost tube; its patterned length is the length L
of the bending section (s_1 in [0, L], eq. 23 and Fig. 5). Tube i's pattern runs from
s_i = L - L_i to the tip s_i = L, so a longer pattern leaves room to push the tube in
(q_i - q_1 < 0). Beyond s_1 = L the tubes are glued inside an uncut tip section, modelled as a
rigid straight extension of length ``tip_length`` along the tip tangent.

The schema is documented in ``config/cppr/README.md``. Every validation error is a
:class:`CaseError` (a ValueError) whose message names the file, the tube and the field, e.g.
``case1.yaml: segments[0].tubes[1] ('tube2').offset: must not change sign ...``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
import re
from typing import Any

import numpy as np
import yaml

from cppr_solver.profiles import Profile, ProfileError, parse_profile
from ctr_models.errors import CtrInputError

__all__ = ['CaseError', 'CaseSpec', 'SegmentSpec', 'SlotDesign', 'TubeSpec', 'load_case',
           'case_from_dict']

LOAD_POINTS = ('centerline', 'stiffness_center')
_TOP_KEYS = {'name', 'description', 'polynomial_order', 'integration_steps', 'load_point',
             'segments', 'tubes', 'tip_length', 'strain_limit'}
_SEGMENT_KEYS = {'name', 'tubes', 'tip_length', 'strain_limit', 'transmission_bending_stiffness'}
_TUBE_KEYS = {'name', 'outer_radius', 'inner_radius', 'patterned_length', 'offset', 'EI_x',
              'EI_y', 'GJ', 'alpha', 'alpha_deg', 'beta', 'beta_deg', 'slots',
              'youngs_modulus', 'shear_modulus', 'description'}
_SLOT_KEYS = {'kerf', 'pitch', 'overlap_angle', 'overlap_angle_deg', 'backbone_angle',
              'backbone_angle_deg'}
#: Samples per pattern used to check profiles (offset sign, positive rigidities).
_CHECK_SAMPLES = 201


class _CaseLoader(yaml.SafeLoader):
    """SafeLoader that also reads 1e-3 and 56.27e9 as floats (YAML 1.1 needs 1.0e-3, 5.6e+9)."""


_CaseLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                   |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                   |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                   |[-+]?\.(?:inf|Inf|INF)
                   |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


class CaseError(CtrInputError):
    """Invalid case content; the message names the offending field."""


@dataclass(frozen=True)
class SlotDesign:
    """Slot pattern of a tube (sec. III-A): kerf lambda, pitch h, overlap angle psi (m, rad)."""

    kerf: float
    pitch: float
    overlap_angle: float
    backbone_angle: float | None = None


@dataclass(frozen=True)
class TubeSpec:
    """One patterned tube; lengths in m, angles in rad, rigidities in N*m^2."""

    name: str
    outer_radius: float
    inner_radius: float
    patterned_length: float
    offset: Profile
    ei_x: Profile
    ei_y: Profile
    gj: Profile
    alpha: float = 0.0
    beta: float = 0.0
    slots: SlotDesign | None = None


@dataclass(frozen=True)
class SegmentSpec:
    """One bending segment of tip-attached tubes (sec. II-J for several in series)."""

    name: str
    tubes: tuple[TubeSpec, ...]
    tip_length: float = 0.0
    strain_limit: float = 0.06
    transmission_bending_stiffness: float = 0.0

    @property
    def length(self) -> float:
        """L: the patterned length of tube 1 (eq. 23, Fig. 5)."""
        return self.tubes[0].patterned_length

    @property
    def n_tubes(self) -> int:
        """Number of tubes in the segment."""
        return len(self.tubes)

    def pattern_start(self, i: int) -> float:
        """s_i where tube i's pattern begins (m); the pattern ends at s_i = L."""
        return self.length - self.tubes[i].patterned_length

    def full_length(self) -> float:
        """L plus the rigid uncut tip section (m)."""
        return self.length + self.tip_length


@dataclass(frozen=True)
class CaseSpec:
    """A whole robot: segments in series (proximal first) and the model settings."""

    name: str
    segments: tuple[SegmentSpec, ...]
    polynomial_order: int = 3
    integration_steps: int = 24
    load_point: str = 'centerline'
    description: str = ''
    source: str = field(default='', compare=False)

    @property
    def n_actuations(self) -> int:
        """Number of actuation values q (one per tube, all segments, proximal first)."""
        return sum(seg.n_tubes for seg in self.segments)

    @property
    def robot_length(self) -> float:
        """Length of the whole robot along s_1 including tip sections (m)."""
        return sum(seg.full_length() for seg in self.segments)

    def actuation_slices(self) -> list[slice]:
        """Slices of the actuation vector that belong to each segment."""
        out, start = [], 0
        for seg in self.segments:
            out.append(slice(start, start + seg.n_tubes))
            start += seg.n_tubes
        return out

    def check_actuation(self, q) -> np.ndarray:
        """Validate an actuation vector (m); return it as an array or raise CaseError.

        Tube i's material at the base of the bending section is s_i(0) = q_i - q_1 (eq. 23);
        it must lie in tube i's pattern (the model needs x_i != 0 there, eq. 13).
        """
        q = np.asarray(q, dtype=float).ravel()
        if q.size != self.n_actuations:
            raise CaseError(f'q: expected {self.n_actuations} actuation values (one per tube), '
                            f'got {q.size}')
        if not np.all(np.isfinite(q)):
            raise CaseError(f'q: values must be finite, got {q.tolist()}')
        for seg_index, (seg, sl) in enumerate(zip(self.segments, self.actuation_slices())):
            qs = q[sl]
            for i in range(1, seg.n_tubes):
                start = qs[i] - qs[0]
                tube = seg.tubes[i]
                k = sl.start + i
                if start < seg.pattern_start(i) - 1e-12:
                    raise CaseError(
                        f'q[{k}]: tube {tube.name!r} pushed too far: s_{i + 1}(0) = q_{i + 1} - '
                        f'q_1 = {start * 1e3:.4g} mm is before its pattern start '
                        f'{seg.pattern_start(i) * 1e3:.4g} mm (segment {seg_index})')
                if start >= 0.5 * seg.length:
                    raise CaseError(
                        f'q[{k}]: tube {tube.name!r} pulled too far: s_{i + 1}(0) = '
                        f'{start * 1e3:.4g} mm leaves less than half the bending section '
                        f'(L = {seg.length * 1e3:.4g} mm, segment {seg_index})')
        return q


def _finite(field_name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CaseError(f'{field_name}: expected a finite number, got {value!r}')
    return float(value)


def _positive(field_name: str, value: Any) -> float:
    v = _finite(field_name, value)
    if v <= 0.0:
        raise CaseError(f'{field_name}: must be > 0, got {v!r}')
    return v


def _angle(where: str, data: dict, key: str, default: float | None = 0.0) -> float | None:
    deg_key = f'{key}_deg'
    if key in data and deg_key in data:
        raise CaseError(f'{where}: give {key} (rad) or {deg_key}, not both')
    if deg_key in data:
        return math.radians(_finite(f'{where}.{deg_key}', data[deg_key]))
    if key in data:
        return _finite(f'{where}.{key}', data[key])
    return default


def _check_keys(where: str, data: Any, allowed: set[str], required: set[str] = frozenset()):
    if not isinstance(data, dict):
        raise CaseError(f'{where}: expected a mapping, got {type(data).__name__}')
    unknown = set(data) - allowed
    if unknown:
        raise CaseError(f'{where}: unknown key(s) {sorted(map(str, unknown))} '
                        f'(known: {", ".join(sorted(allowed))})')
    missing = required - set(data)
    if missing:
        raise CaseError(f'{where}: missing required key(s) {sorted(missing)}')


def _parse_slots(where: str, data: Any) -> SlotDesign:
    _check_keys(where, data, _SLOT_KEYS, {'kerf', 'pitch'})
    overlap = _angle(where, data, 'overlap_angle', None)
    if overlap is None:
        raise CaseError(f'{where}: missing overlap_angle (rad) or overlap_angle_deg')
    if not 0.0 < overlap < 2.0 * math.pi:
        raise CaseError(f'{where}.overlap_angle: must be in (0, 2 pi) rad, got {overlap!r}')
    return SlotDesign(kerf=_positive(f'{where}.kerf', data['kerf']),
                      pitch=_positive(f'{where}.pitch', data['pitch']),
                      overlap_angle=overlap,
                      backbone_angle=_angle(where, data, 'backbone_angle', None))


def _parse_tube(where: str, data: Any) -> TubeSpec:
    _check_keys(where, data, _TUBE_KEYS,
                {'name', 'outer_radius', 'inner_radius', 'patterned_length', 'offset',
                 'EI_x', 'EI_y', 'GJ'})
    name = data['name']
    if not isinstance(name, str) or not name:
        raise CaseError(f'{where}.name: expected a non-empty string, got {name!r}')
    where = f"{where} ({name!r})"
    outer = _positive(f'{where}.outer_radius', data['outer_radius'])
    inner = _positive(f'{where}.inner_radius', data['inner_radius'])
    if inner >= outer:
        raise CaseError(f'{where}.inner_radius: must be < outer_radius ({outer!r}), got {inner!r}')
    profiles = {}
    for key in ('offset', 'EI_x', 'EI_y', 'GJ'):
        try:
            profiles[key] = parse_profile(f'{where}.{key}', data[key])
        except ProfileError as exc:
            raise CaseError(str(exc)) from None
    slots = _parse_slots(f'{where}.slots', data['slots']) if data.get('slots') else None
    for key in ('youngs_modulus', 'shear_modulus'):
        if key in data:
            _positive(f'{where}.{key}', data[key])
    return TubeSpec(name=name, outer_radius=outer, inner_radius=inner,
                    patterned_length=_positive(f'{where}.patterned_length',
                                               data['patterned_length']),
                    offset=profiles['offset'], ei_x=profiles['EI_x'], ei_y=profiles['EI_y'],
                    gj=profiles['GJ'], alpha=_angle(where, data, 'alpha'),
                    beta=_angle(where, data, 'beta'), slots=slots)


def _check_tube_profiles(where: str, seg: SegmentSpec, i: int):
    """Check x_i, EI and GJ over tube i's pattern: x_i != 0 with one sign, |x_i| < r_o, > 0."""
    tube = seg.tubes[i]
    s = np.linspace(seg.pattern_start(i), seg.length, _CHECK_SAMPLES)
    x = np.asarray(tube.offset(s)) * np.ones_like(s)
    if np.any(x == 0.0) or (np.any(x > 0) and np.any(x < 0)):
        raise CaseError(f'{where}.offset: must not be zero or change sign over the pattern '
                        f's_{i + 1} in [{s[0]:.6g}, {s[-1]:.6g}] m (eq. 13 divides by x_i); '
                        f'range [{x.min():.6g}, {x.max():.6g}] m')
    if np.any(np.abs(x) >= tube.outer_radius):
        raise CaseError(f'{where}.offset: |x_i| must stay below outer_radius '
                        f'{tube.outer_radius:.6g} m, reaches {np.abs(x).max():.6g} m')
    for key, prof in (('EI_x', tube.ei_x), ('EI_y', tube.ei_y), ('GJ', tube.gj)):
        v = np.asarray(prof(s)) * np.ones_like(s)
        if np.any(v <= 0.0) or not np.all(np.isfinite(v)):
            raise CaseError(f'{where}.{key}: must be > 0 over the pattern s_{i + 1} in '
                            f'[{s[0]:.6g}, {s[-1]:.6g}] m; minimum {v.min():.6g} N*m^2')


def _parse_segment(where: str, data: dict, defaults: dict) -> SegmentSpec:
    tubes_data = data.get('tubes')
    if not isinstance(tubes_data, list) or len(tubes_data) < 2:
        raise CaseError(f'{where}.tubes: expected a list of at least 2 tubes (outermost first)')
    tubes = tuple(_parse_tube(f'{where}.tubes[{k}]', t) for k, t in enumerate(tubes_data))
    names = [t.name for t in tubes]
    if len(set(names)) != len(names):
        raise CaseError(f'{where}.tubes: tube names must be unique, got {names}')
    for k in range(1, len(tubes)):
        if tubes[k].outer_radius > tubes[k - 1].inner_radius:
            raise CaseError(f'{where}.tubes[{k}] ({tubes[k].name!r}).outer_radius: '
                            f'{tubes[k].outer_radius!r} m does not fit inside tube {k} '
                            f'(inner_radius {tubes[k - 1].inner_radius!r} m); tube 1 is '
                            'the outermost')
    def setting(key, default):
        return data.get(key, defaults.get(key, default))
    tip = _finite(f'{where}.tip_length', setting('tip_length', 0.0))
    if tip < 0:
        raise CaseError(f'{where}.tip_length: must be >= 0, got {tip!r}')
    strain = _finite(f'{where}.strain_limit', setting('strain_limit', 0.06))
    if not 0.0 < strain < 0.2:
        raise CaseError(f'{where}.strain_limit: must be in (0, 0.2), got {strain!r}')
    trans = _finite(f'{where}.transmission_bending_stiffness',
                    data.get('transmission_bending_stiffness', 0.0))
    if trans < 0:
        raise CaseError(f'{where}.transmission_bending_stiffness: must be >= 0, got {trans!r}')
    name = data.get('name', where)
    seg = SegmentSpec(name=str(name), tubes=tubes, tip_length=tip, strain_limit=strain,
                      transmission_bending_stiffness=trans)
    for k in range(len(tubes)):
        _check_tube_profiles(f'{where}.tubes[{k}] ({tubes[k].name!r})', seg, k)
    return seg


def case_from_dict(data: Any, source: str = '<dict>') -> CaseSpec:
    """Build and validate a CaseSpec from the parsed YAML mapping."""
    try:
        return _case_from_dict(data, source)
    except CaseError as exc:
        raise CaseError(f'{Path(source).name}: {exc}') from None


def _case_from_dict(data: Any, source: str) -> CaseSpec:
    _check_keys('<top level>', data, _TOP_KEYS, {'name'})
    if ('segments' in data) == ('tubes' in data):
        raise CaseError('<top level>: give either tubes (one segment) or segments (a list)')
    if 'segments' in data:
        segs = data['segments']
        if not isinstance(segs, list) or not segs:
            raise CaseError('segments: expected a non-empty list of segments, proximal first')
        segments = []
        for k, seg in enumerate(segs):
            _check_keys(f'segments[{k}]', seg, _SEGMENT_KEYS, {'tubes'})
            segments.append(_parse_segment(f'segments[{k}]', seg, data))
    else:
        single = {key: data[key] for key in ('tubes', 'tip_length', 'strain_limit')
                  if key in data}
        single['name'] = data['name']
        segments = [_parse_segment('segments[0]', single, {})]
    if segments[0].transmission_bending_stiffness != 0.0:
        raise CaseError('segments[0].transmission_bending_stiffness: the first segment has no '
                        'proximal segment to carry its transmission; must be 0')
    order = data.get('polynomial_order', 3)
    if isinstance(order, bool) or not isinstance(order, int) or not 0 <= order <= 10:
        raise CaseError(f'polynomial_order: expected an integer N in [0, 10] (eqs. 14-15), '
                        f'got {order!r}')
    steps = data.get('integration_steps', 24)
    if isinstance(steps, bool) or not isinstance(steps, int) or not 4 <= steps <= 400:
        raise CaseError(f'integration_steps: expected an integer in [4, 400], got {steps!r}')
    load_point = data.get('load_point', 'centerline')
    if load_point not in LOAD_POINTS:
        raise CaseError(f'load_point: must be one of {list(LOAD_POINTS)}, got {load_point!r}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise CaseError(f'description: expected a string, got {description!r}')
    return CaseSpec(name=str(data['name']), segments=tuple(segments), polynomial_order=order,
                    integration_steps=steps, load_point=load_point, description=description,
                    source=source)


def load_case(path: str | Path) -> CaseSpec:
    """Read and validate a case file; raise CaseError naming the file and field."""
    source = str(path)
    name = Path(source).name
    try:
        text = Path(path).read_text(encoding='utf-8')
    except FileNotFoundError:
        raise CaseError(f"{name}: case file '{source}' does not exist") from None
    except OSError as exc:
        raise CaseError(f"{name}: cannot read '{source}': {exc.strerror}") from None
    try:
        data = yaml.load(text, Loader=_CaseLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise CaseError(f'{name}: invalid YAML{where}: '
                        f'{getattr(exc, "problem", None) or exc}') from None
    return case_from_dict(data, source)

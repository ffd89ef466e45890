"""Tube sets: the tubes of a concentric tube robot, outermost first, loaded from YAML.

A tube-set file looks like::

    name: seed002_three_tube
    description: free text (optional)
    tubes:                       # outermost (tube 1) first
      - name: outer
        outer_diameter: 2.57e-3  # m (optional when stiffnesses are given directly)
        inner_diameter: 2.30e-3  # m
        youngs_modulus: 60.0e9   # Pa  } material form: needs both diameters and
        poissons_ratio: 0.33     #     } poissons_ratio or shear_modulus
        sections:                # proximal -> distal
          - {length: 0.10, precurvature: [0.0, 0.0]}     # m, 1/m (u_x*, u_y*)
          - {length: 0.15, precurvature: [4.348, 0.0]}

Numbers follow YAML 1.2 (``65e9``, ``1.2e-3`` are floats, as in ROS 2 parameter files;
plain PyYAML would read them as strings). Or, instead of the material keys,
``bending_stiffness`` (EI) and ``torsional_stiffness`` (GJ) in N·m² directly.
EI = E·π(OD⁴ − ID⁴)/64 and GJ = G·π(OD⁴ − ID⁴)/32 with G = E / (2(1 + ν)) unless
``shear_modulus`` is given.

Precurvature (u_x*, u_y*) is expressed in the tube's material frame. Every validation error is a
:class:`TubeSetError` whose message names the tube and the field, e.g.
``tube 'inner' (tubes[2]).sections[0].length: must be > 0, got -0.01``.
"""
from __future__ import annotations

from dataclasses import dataclass
import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ctr_models.errors import CtrInputError
from ctr_models.yaml_util import safe_load as _yaml_load

__all__ = ['Section', 'Tube', 'TubeSet', 'TubeSetError', 'load_tubeset']

_TOP_KEYS = {'name', 'description', 'tubes'}
_TUBE_REQUIRED = {'name', 'sections'}
_TUBE_DIRECT = {'bending_stiffness', 'torsional_stiffness'}
_TUBE_MATERIAL = {'youngs_modulus', 'poissons_ratio', 'shear_modulus'}
_TUBE_GEOMETRY = {'outer_diameter', 'inner_diameter'}
_TUBE_KEYS = _TUBE_REQUIRED | _TUBE_DIRECT | _TUBE_MATERIAL | _TUBE_GEOMETRY | {'description'}
_SECTION_KEYS = {'length', 'precurvature'}


class TubeSetError(CtrInputError):
    """Invalid tube-set content; the message names the tube and the field."""


@dataclass(frozen=True)
class Section:
    """A section of constant precurvature.

    ``length`` in m; ``precurvature`` = (u_x*, u_y*) in 1/m, in the tube's material frame.
    """

    length: float
    precurvature: tuple[float, float]

    def __post_init__(self):
        _check_positive('length', self.length)
        if len(self.precurvature) != 2:
            raise TubeSetError(f'precurvature: expected 2 values [u_x, u_y], '
                               f'got {len(self.precurvature)}')
        for k, value in enumerate(self.precurvature):
            _check_finite(f'precurvature[{k}]', value)
        object.__setattr__(self, 'length', float(self.length))
        object.__setattr__(self, 'precurvature', tuple(float(v) for v in self.precurvature))


@dataclass(frozen=True)
class Tube:
    """One tube: stiffnesses EI and GJ (N·m²) and its sections, proximal to distal."""

    name: str
    bending_stiffness: float
    torsional_stiffness: float
    sections: tuple[Section, ...]
    outer_diameter: float | None = None
    inner_diameter: float | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TubeSetError(f'name: must be a non-empty string, got {self.name!r}')
        _check_positive('bending_stiffness', self.bending_stiffness)
        _check_positive('torsional_stiffness', self.torsional_stiffness)
        if len(self.sections) == 0:
            raise TubeSetError('sections: a tube needs at least one section')
        object.__setattr__(self, 'sections', tuple(self.sections))
        object.__setattr__(self, 'bending_stiffness', float(self.bending_stiffness))
        object.__setattr__(self, 'torsional_stiffness', float(self.torsional_stiffness))
        od, idia = self.outer_diameter, self.inner_diameter
        if od is not None:
            _check_positive('outer_diameter', od)
        if idia is not None:
            _check_finite('inner_diameter', idia)
            if idia < 0:
                raise TubeSetError(f'inner_diameter: must be >= 0, got {idia!r}')
        if od is not None and idia is not None and idia >= od:
            raise TubeSetError(
                f'inner_diameter: must be < outer_diameter ({od!r}), got {idia!r}')

    @property
    def length(self) -> float:
        """Total length (m): the sum of the section lengths."""
        return float(sum(section.length for section in self.sections))

    def section_ends(self) -> np.ndarray:
        """Arc length of each section's distal end measured from the tube's proximal end (m)."""
        return np.cumsum([section.length for section in self.sections])


@dataclass(frozen=True)
class TubeSet:
    """The tubes of a robot, outermost (tube 1) first."""

    name: str
    tubes: tuple[Tube, ...]

    def __post_init__(self):
        if len(self.tubes) == 0:
            raise TubeSetError('tubes: a tube set needs at least one tube')
        object.__setattr__(self, 'tubes', tuple(self.tubes))
        names = [tube.name for tube in self.tubes]
        for index, name in enumerate(names):
            if names.index(name) != index:
                raise TubeSetError(f'{_tube_label(name, index)}.name: duplicate tube name')
        for index in range(1, len(self.tubes)):
            _check_nesting(self.tubes[index - 1], self.tubes[index], index)

    @property
    def n_tubes(self) -> int:
        """Number of tubes."""
        return len(self.tubes)

    def bending_stiffnesses(self) -> np.ndarray:
        """EI of every tube (N·m²), shape (n,)."""
        return np.array([tube.bending_stiffness for tube in self.tubes])

    def torsional_stiffnesses(self) -> np.ndarray:
        """GJ of every tube (N·m²), shape (n,)."""
        return np.array([tube.torsional_stiffness for tube in self.tubes])

    def lengths(self) -> np.ndarray:
        """Total length of every tube (m), shape (n,)."""
        return np.array([tube.length for tube in self.tubes])

    @classmethod
    def from_dict(cls, data: dict, source: str = '<dict>') -> TubeSet:
        """Build and validate a tube set from parsed YAML; ``source`` prefixes error messages."""
        try:
            return _parse_tubeset(data)
        except TubeSetError as error:
            raise TubeSetError(f'{source}: {error}') from None

    def to_dict(self) -> dict[str, Any]:
        """Return the tube set in the direct-stiffness file form (round-trips via from_dict)."""
        tubes = []
        for tube in self.tubes:
            entry: dict[str, Any] = {
                'name': tube.name,
                'bending_stiffness': tube.bending_stiffness,
                'torsional_stiffness': tube.torsional_stiffness,
                'sections': [{'length': s.length, 'precurvature': list(s.precurvature)}
                             for s in tube.sections]}
            if tube.outer_diameter is not None:
                entry['outer_diameter'] = tube.outer_diameter
            if tube.inner_diameter is not None:
                entry['inner_diameter'] = tube.inner_diameter
            tubes.append(entry)
        return {'name': self.name, 'tubes': tubes}

    def content_hash(self) -> str:
        """Return a stable sha256 hex digest of the physical content.

        Names are left out: two files describing the same tubes hash alike. Floats enter
        through ``float.hex`` so the digest does not depend on how numbers were printed.
        """
        content = [
            {'EI': tube.bending_stiffness.hex(), 'GJ': tube.torsional_stiffness.hex(),
             'OD': None if tube.outer_diameter is None else float(tube.outer_diameter).hex(),
             'ID': None if tube.inner_diameter is None else float(tube.inner_diameter).hex(),
             'sections': [[s.length.hex(), s.precurvature[0].hex(), s.precurvature[1].hex()]
                          for s in tube.sections]}
            for tube in self.tubes]
        text = json.dumps(content, sort_keys=True, separators=(',', ':'))
        return hashlib.sha256(text.encode('utf-8')).hexdigest()


def load_tubeset(path) -> TubeSet:
    """Load and validate a tube-set YAML file; errors name the file, tube and field."""
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as error:
        raise TubeSetError(f'{path}: cannot read tube-set file: {error.strerror}') from None
    try:
        data = _yaml_load(text)   # YAML 1.2 numbers: 60.0e9, 1.2e-3
    except yaml.YAMLError as error:
        raise TubeSetError(f'{path}: not valid YAML: {error}') from None
    return TubeSet.from_dict(data, source=str(path))


# --------------------------------------------------------------------------------------------
# Parsing with field paths in the messages

def _tube_label(name, index: int) -> str:
    return f'tube {name!r} (tubes[{index}])' if name is not None else f'tubes[{index}]'


def _check_finite(field: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TubeSetError(f'{field}: must be a number, got {value!r}')
    if not math.isfinite(value):
        raise TubeSetError(f'{field}: must be finite, got {value!r}')
    return float(value)


def _check_positive(field: str, value) -> float:
    value = _check_finite(field, value)
    if value <= 0:
        raise TubeSetError(f'{field}: must be > 0, got {value!r}')
    return value


def _check_keys(where: str, data, allowed: set[str], required: set[str]) -> None:
    if not isinstance(data, dict):
        raise TubeSetError(f'{where}: must be a mapping, got {type(data).__name__}')
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise TubeSetError(f'{where}.{unknown[0]}: unknown key (allowed: '
                           f'{", ".join(sorted(allowed))})')
    missing = sorted(required - set(data))
    if missing:
        raise TubeSetError(f'{where}.{missing[0]}: missing required field')


def _check_nesting(outer: Tube, inner: Tube, inner_index: int) -> None:
    """Tube ``inner_index`` must fit inside the tube listed before it."""
    if outer.inner_diameter is not None and inner.outer_diameter is not None \
            and inner.outer_diameter > outer.inner_diameter:
        raise TubeSetError(
            f'{_tube_label(inner.name, inner_index)}.outer_diameter: {inner.outer_diameter!r} '
            f'does not fit inside tube {outer.name!r} (tubes[{inner_index - 1}]) of '
            f'inner_diameter {outer.inner_diameter!r}')


def _parse_tubeset(data) -> TubeSet:
    _check_keys('tube set', data, _TOP_KEYS, {'name', 'tubes'})
    name = data['name']
    if not isinstance(name, str) or not name:
        raise TubeSetError(f'name: must be a non-empty string, got {name!r}')
    tubes_data = data['tubes']
    if not isinstance(tubes_data, list) or not tubes_data:
        raise TubeSetError('tubes: must be a non-empty list of tubes (outermost first)')
    tubes = tuple(_parse_tube(entry, index) for index, entry in enumerate(tubes_data))
    # Re-raise TubeSet-level checks (duplicates, nesting) with their tube labels as they are.
    return TubeSet(name=name, tubes=tubes)


def _parse_tube(data, index: int) -> Tube:
    name = data.get('name') if isinstance(data, dict) else None
    label = _tube_label(name, index)
    _check_keys(label, data, _TUBE_KEYS, _TUBE_REQUIRED)
    if not isinstance(name, str) or not name:
        raise TubeSetError(f'{label}.name: must be a non-empty string, got {name!r}')
    od = _optional_diameter(data, 'outer_diameter', label)
    idia = _optional_diameter(data, 'inner_diameter', label)
    if od is not None and od <= 0:
        raise TubeSetError(f'{label}.outer_diameter: must be > 0, got {od!r}')
    if od is not None and idia is not None and idia >= od:
        raise TubeSetError(f'{label}.inner_diameter: must be < outer_diameter ({od!r}), '
                           f'got {idia!r}')
    bending, torsional = _parse_stiffness(data, label, od, idia)
    sections = data['sections']
    if not isinstance(sections, list) or not sections:
        raise TubeSetError(f'{label}.sections: must be a non-empty list (proximal to distal)')
    parsed = tuple(_parse_section(entry, f'{label}.sections[{k}]')
                   for k, entry in enumerate(sections))
    return Tube(name=name, bending_stiffness=bending, torsional_stiffness=torsional,
                sections=parsed, outer_diameter=od, inner_diameter=idia)


def _optional_diameter(data: dict, key: str, label: str) -> float | None:
    if key not in data or data[key] is None:
        return None
    value = _with_label(label, key, _check_finite, data[key])
    if value < 0:
        raise TubeSetError(f'{label}.{key}: must be >= 0, got {value!r}')
    return value


def _with_label(label: str, key: str, check, value):
    try:
        return check(key, value)
    except TubeSetError as error:
        raise TubeSetError(f'{label}.{error}') from None


def _parse_stiffness(data: dict, label: str, od, idia) -> tuple[float, float]:
    direct = _TUBE_DIRECT & set(data)
    material = _TUBE_MATERIAL & set(data)
    if direct and material:
        raise TubeSetError(f'{label}.{sorted(material)[0]}: give either bending_stiffness and '
                           f'torsional_stiffness, or material properties, not both')
    if direct:
        for key in sorted(_TUBE_DIRECT - direct):
            raise TubeSetError(f'{label}.{key}: missing required field (with {sorted(direct)[0]})')
        return (_with_label(label, 'bending_stiffness', _check_positive,
                            data['bending_stiffness']),
                _with_label(label, 'torsional_stiffness', _check_positive,
                            data['torsional_stiffness']))
    if 'youngs_modulus' not in data:
        raise TubeSetError(f'{label}.youngs_modulus: missing required field (or give '
                           f'bending_stiffness and torsional_stiffness)')
    youngs = _with_label(label, 'youngs_modulus', _check_positive, data['youngs_modulus'])
    for key, value in (('outer_diameter', od), ('inner_diameter', idia)):
        if value is None:
            raise TubeSetError(f'{label}.{key}: required with youngs_modulus')
    if 'shear_modulus' in data and 'poissons_ratio' in data:
        raise TubeSetError(f'{label}.shear_modulus: give poissons_ratio or shear_modulus, '
                           f'not both')
    if 'shear_modulus' in data:
        shear = _with_label(label, 'shear_modulus', _check_positive, data['shear_modulus'])
    elif 'poissons_ratio' in data:
        nu = _with_label(label, 'poissons_ratio', _check_finite, data['poissons_ratio'])
        if not -1.0 < nu <= 0.5:
            raise TubeSetError(f'{label}.poissons_ratio: must be in (-1, 0.5], got {nu!r}')
        shear = youngs / (2.0 * (1.0 + nu))
    else:
        raise TubeSetError(f'{label}.poissons_ratio: missing required field (or shear_modulus)')
    area_moment = math.pi * (od ** 4 - idia ** 4) / 64.0   # second moment of area I
    return youngs * area_moment, shear * 2.0 * area_moment   # EI, GJ with J = 2I


def _parse_section(data, where: str) -> Section:
    _check_keys(where, data, _SECTION_KEYS, _SECTION_KEYS)
    length = _with_label(where, 'length', _check_positive, data['length'])
    curvature = data['precurvature']
    if not isinstance(curvature, (list, tuple)) or len(curvature) != 2:
        raise TubeSetError(f'{where}.precurvature: must be a list [u_x, u_y] (1/m), '
                           f'got {curvature!r}')
    values = tuple(_with_label(where, f'precurvature[{k}]', _check_finite, v)
                   for k, v in enumerate(curvature))
    return Section(length=length, precurvature=values)

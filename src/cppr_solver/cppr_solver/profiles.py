"""Tube properties as functions of the material coordinate s_i (seed 001, sec. II-B and II-F).

The stiffness-center offset x_i(s_i) of eq. (1) and the rigidities (EI)_x, (EI)_y, (GJ) of
eq. (17) may be constant, linear, polynomial or tabulated along the tube. Every kind is held
as one :class:`Profile`, a piecewise polynomial (like ``scipy.interpolate.PPoly``) that can be
evaluated on numpy arrays (baseline, reports) and on casadi symbols (the fast solver).

Case-file forms (values in SI, ``s`` in metres of s_i)::

    offset: -1.09e-3                                      # constant
    offset: {constant: -1.09e-3}
    offset: {linear: {s: [-0.005, 0.030], values: [-1.2e-3, -0.8e-3]}}
    offset: {polynomial: [-1.2e-3, 10.0e-3]}              # c0 + c1 s_i + c2 s_i^2 ...
    offset: {table: {s: [...], values: [...], interpolation: cubic}}   # or linear

Linear, polynomial and tabulated profiles extrapolate with their end pieces; the case loader
checks the values over the part of the tube that can enter the bending section.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from ctr_models.errors import CtrInputError

__all__ = ['Profile', 'ProfileError', 'parse_profile']


class ProfileError(CtrInputError):
    """A profile description is invalid; the message names the field."""


@dataclass(frozen=True)
class Profile:
    """Piecewise polynomial in s: piece j covers [breaks[j], breaks[j+1]).

    ``coefficients[j]`` holds the piece's coefficients in ascending powers of
    (s - breaks[j]). The first piece extends to -inf and the last to +inf.
    """

    breaks: tuple[float, ...]
    coefficients: tuple[tuple[float, ...], ...]
    description: str = ''

    def __post_init__(self):
        if len(self.coefficients) != max(1, len(self.breaks) - 1):
            raise ProfileError('profile: need one coefficient row per interval')

    @property
    def is_constant(self) -> bool:
        """Whether the profile is one constant value."""
        return len(self.coefficients) == 1 and all(c == 0.0 for c in self.coefficients[0][1:])

    def _piece_start(self, j: int) -> float:
        return self.breaks[j] if self.breaks else 0.0

    def __call__(self, s):
        """Evaluate on a float or a numpy array of s values (m)."""
        s_arr = np.asarray(s, dtype=float)
        if len(self.coefficients) == 1:
            out = _horner(self.coefficients[0], s_arr - self._piece_start(0))
        else:
            inner = np.asarray(self.breaks[1:-1])
            index = np.searchsorted(inner, s_arr, side='right')
            out = np.empty_like(s_arr)
            for j, coeffs in enumerate(self.coefficients):
                mask = index == j
                if np.any(mask):
                    out[mask] = _horner(coeffs, s_arr[mask] - self.breaks[j])
        return float(out) if np.ndim(out) == 0 else out

    def derivative(self, s):
        """Evaluate d(profile)/ds on a float or numpy array."""
        deriv = Profile(self.breaks, tuple(_derivative_coeffs(c) for c in self.coefficients))
        return deriv(s)

    def symbolic(self, s):
        """Evaluate on a casadi SX/MX expression (nested if_else over the pieces)."""
        import casadi as ca

        if len(self.coefficients) == 1:
            return _horner(self.coefficients[0], s - self._piece_start(0))
        expr = _horner(self.coefficients[-1], s - self.breaks[-2])
        for j in range(len(self.coefficients) - 2, -1, -1):
            piece = _horner(self.coefficients[j], s - self.breaks[j])
            expr = ca.if_else(s < self.breaks[j + 1], piece, expr)
        return expr

    def scaled(self, factor: float) -> Profile:
        """Return the profile multiplied by a constant."""
        return Profile(self.breaks, tuple(tuple(factor * c for c in row)
                                          for row in self.coefficients), self.description)


def _horner(coeffs, t):
    out = 0.0 * t + coeffs[-1]
    for c in reversed(coeffs[:-1]):
        out = out * t + c
    return out


def _derivative_coeffs(coeffs):
    if len(coeffs) == 1:
        return (0.0,)
    return tuple(k * c for k, c in enumerate(coeffs) if k > 0)


def constant(value: float) -> Profile:
    """Return a constant profile."""
    return Profile((), ((float(value),),), f'constant {value:g}')


def _numbers(field: str, values: Any, minimum: int) -> list[float]:
    if not isinstance(values, (list, tuple)) or len(values) < minimum:
        raise ProfileError(f'{field}: expected a list of at least {minimum} numbers, '
                           f'got {values!r}')
    out = []
    for k, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ProfileError(f'{field}[{k}]: expected a finite number, got {v!r}')
        out.append(float(v))
    return out


def _table(field: str, spec: Any, kind: str) -> Profile:
    if not isinstance(spec, dict):
        raise ProfileError(f'{field}: expected a mapping with keys s and values, got {spec!r}')
    unknown = set(spec) - {'s', 'values', 'interpolation'}
    if unknown:
        raise ProfileError(f'{field}: unknown key(s) {sorted(unknown)} '
                           '(known: s, values, interpolation)')
    for key in ('s', 'values'):
        if key not in spec:
            raise ProfileError(f'{field}.{key}: missing')
    minimum = 2
    s = _numbers(f'{field}.s', spec['s'], minimum)
    values = _numbers(f'{field}.values', spec['values'], minimum)
    if len(s) != len(values):
        raise ProfileError(f'{field}: s has {len(s)} entries but values has {len(values)}')
    if any(b <= a for a, b in zip(s, s[1:])):
        raise ProfileError(f'{field}.s: must be strictly increasing, got {s}')
    interpolation = spec.get('interpolation', 'linear')
    if kind == 'linear':
        if len(s) != 2:
            raise ProfileError(f'{field}: a linear profile takes exactly two points, '
                               f'got {len(s)} (use table for more)')
        interpolation = 'linear'
    if interpolation == 'linear':
        rows = [(values[j], (values[j + 1] - values[j]) / (s[j + 1] - s[j]))
                for j in range(len(s) - 1)]
        return Profile(tuple(s), tuple(rows), f'{kind} through {len(s)} points')
    if interpolation == 'cubic':
        if len(s) < 3:
            raise ProfileError(f'{field}: cubic interpolation needs at least 3 points')
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(s, values, bc_type='natural')
        # scipy stores descending powers; Profile stores ascending ones.
        rows = [tuple(float(c) for c in spline.c[::-1, j]) for j in range(len(s) - 1)]
        return Profile(tuple(s), tuple(rows), f'natural cubic spline through {len(s)} points')
    raise ProfileError(f'{field}.interpolation: must be linear or cubic, got {interpolation!r}')


def parse_profile(field: str, spec: Any) -> Profile:
    """Build a Profile from its case-file form; errors name ``field``."""
    if isinstance(spec, bool):
        raise ProfileError(f'{field}: expected a number or a profile mapping, got {spec!r}')
    if isinstance(spec, (int, float)):
        if not math.isfinite(spec):
            raise ProfileError(f'{field}: must be finite, got {spec!r}')
        return constant(float(spec))
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ProfileError(f'{field}: expected a number or a mapping with one of the keys '
                           f'constant, linear, polynomial, table; got {spec!r}')
    (kind, body), = spec.items()
    if kind == 'constant':
        return parse_profile(f'{field}.constant', body)
    if kind == 'polynomial':
        coeffs = _numbers(f'{field}.polynomial', body, 1)
        return Profile((), (tuple(coeffs),), f'polynomial of degree {len(coeffs) - 1}')
    if kind in ('linear', 'table'):
        return _table(f'{field}.{kind}', body, kind)
    raise ProfileError(f'{field}: unknown profile kind {kind!r} '
                       '(known: constant, linear, polynomial, table)')

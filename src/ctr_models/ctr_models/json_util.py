"""Strict JSON for every ``--json`` output and report file of the project.

Python's ``json`` writes bare ``NaN`` and ``Infinity``, which JSON parsers outside Python
reject; here a non-finite number becomes ``null`` and numpy scalars become numbers.
"""
from __future__ import annotations

import json
import math

import numpy as np


def strict(value):
    """Return ``value`` with non-finite floats as None and numpy scalars/arrays as builtins."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.integer):
        value = int(value)
    elif isinstance(value, np.floating):
        value = float(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    return value


def dumps(value, **kwargs) -> str:
    """``json.dumps`` of :func:`strict` ``(value)``, refusing anything non-finite left."""
    return json.dumps(strict(value), allow_nan=False, **kwargs)

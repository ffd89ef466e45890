"""Strict JSON: no bare NaN / Infinity, numpy values as plain numbers."""
import json
import math

import numpy as np
import pytest

from ctr_models import json_util


def _refuse(name):
    raise ValueError(f'non-strict constant {name}')


def test_non_finite_numbers_become_null_and_numpy_values_plain_numbers():
    value = {'a': math.nan, 'b': [1.0, math.inf, (-math.inf, 2)], 'c': np.float64(np.nan),
             'd': np.int64(3), 'e': np.array([1.5, np.nan]), 'f': 'text', 'g': None}
    text = json_util.dumps(value)
    assert json.loads(text, parse_constant=_refuse) == {
        'a': None, 'b': [1.0, None, [None, 2]], 'c': None, 'd': 3, 'e': [1.5, None],
        'f': 'text', 'g': None}


def test_plain_json_dumps_would_not_be_strict():
    with pytest.raises(ValueError):
        json.loads(json.dumps({'a': math.nan}), parse_constant=_refuse)

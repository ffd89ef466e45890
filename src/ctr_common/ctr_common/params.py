"""Declared-once ROS parameters with validation, and parameter-file checks.

A node lists its parameters as :class:`ParameterSpec` objects in a class
attribute ``PARAMETERS``. :func:`check_parameter_files` validates the
``--params-file`` files against that list *before* ``rclpy.init`` (so a typo,
a wrong type or an out-of-range value is reported with the file and field
named, and the node never starts), and :func:`declare_parameters` declares
each parameter once, with its description and range, and returns the values.

This module imports rclpy lazily (only :func:`declare_parameters` needs it),
so the validation is usable and testable without ROS.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import math
from pathlib import Path
import types
from typing import Any

import yaml

from ctr_models.errors import CtrInputError
from ctr_models.yaml_util import safe_load as yaml12_load


class ParameterError(CtrInputError):
    """A parameter value (from a file, the command line or a default) is invalid."""

    def __init__(self, field: str, reason: str, source: str | None = None):
        self.field = field
        self.reason = reason
        self.source = source
        where = f'{source}: ' if source else ''
        super().__init__(f'{where}{field}: {reason}')


_SCALAR_TYPES = (bool, int, float, str)


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter: name, default (which fixes its type), description, limits.

    ``min``/``max`` bound numbers (each element for arrays); ``choices`` lists
    allowed values; ``length`` fixes an array's length (``None``: any, ``-1``:
    non-empty). Integers are accepted for float parameters.
    """

    name: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple | None = None
    length: int | None = None

    @property
    def element_type(self) -> type:
        """Python type of the value, or of each element for arrays."""
        if isinstance(self.default, (list, tuple)):
            if not self.default:
                raise TypeError(f'parameter {self.name}: array default must not be empty '
                                '(its first element fixes the type)')
            return type(self.default[0])
        return type(self.default)

    @property
    def is_array(self) -> bool:
        """Whether the parameter is an array parameter."""
        return isinstance(self.default, (list, tuple))

    def validate(self, value: Any) -> Any:
        """Return ``value`` coerced to the parameter's type, or raise ParameterError."""
        if self.is_array:
            if not isinstance(value, (list, tuple)):
                raise ParameterError(self.name, f'expected a list of {self._type_name()}, '
                                     f'got {value!r}')
            if self.length == -1 and len(value) == 0:
                raise ParameterError(self.name, 'must not be empty')
            if self.length not in (None, -1) and len(value) != self.length:
                raise ParameterError(self.name, f'expected {self.length} values, got {len(value)}')
            return [self._validate_scalar(v, f'{self.name}[{i}]') for i, v in enumerate(value)]
        return self._validate_scalar(value, self.name)

    def _type_name(self) -> str:
        return {bool: 'booleans', int: 'integers', float: 'numbers', str: 'strings'}.get(
            self.element_type, self.element_type.__name__)

    def _validate_scalar(self, value: Any, field: str) -> Any:
        kind = self.element_type
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if kind is bool and not isinstance(value, bool):
            raise ParameterError(field, f'expected true or false, got {value!r}')
        if kind is not bool and (isinstance(value, bool) or not isinstance(value, kind)):
            raise ParameterError(field, f'expected {kind.__name__}, got {value!r}')
        if kind is float and not math.isfinite(value):
            raise ParameterError(field, f'must be finite, got {value!r}')
        if self.min is not None and value < self.min:
            raise ParameterError(field, f'must be >= {self.min}, got {value!r}')
        if self.max is not None and value > self.max:
            raise ParameterError(field, f'must be <= {self.max}, got {value!r}')
        if self.choices is not None and value not in self.choices:
            raise ParameterError(field, f'must be one of {list(self.choices)}, got {value!r}')
        return value


def _flatten(prefix: str, tree: dict) -> dict[str, Any]:
    """Flatten nested ros__parameters dicts into dotted names, as rcl does."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(f'{name}.', value))
        else:
            flat[name] = value
    return flat


def _node_matches(key: str, node_name: str, namespace: str) -> bool:
    key = str(key)
    if key in ('/**', '**'):
        return True
    full = f'{namespace.rstrip("/")}/{node_name}' if namespace else f'/{node_name}'
    return key in (node_name, full, f'/**/{node_name}') or key.lstrip('/') == full.lstrip('/')


def load_parameter_file(path: str | Path, node_name: str,
                        namespace: str = '') -> dict[str, Any]:
    """Read a ROS 2 parameter file; return this node's parameters as a flat dict.

    Raises ParameterError naming the file (and the line for YAML syntax errors)
    when the file is missing, unreadable, not YAML, or not in the
    ``node_name: ros__parameters: {...}`` form.
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding='utf-8')
    except FileNotFoundError:
        raise ParameterError('--params-file', f"parameter file '{source}' does not exist") \
            from None
    except OSError as exc:
        raise ParameterError('--params-file', f"cannot read '{source}': {exc.strerror}") \
            from None
    try:
        data = yaml12_load(text)     # 65e9, 1.2e-3 are doubles, as for ROS's own parser
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or str(exc)
        raise ParameterError('<yaml>', f'invalid YAML{where}: {problem}', source) from None
    if not isinstance(data, dict):
        raise ParameterError('<top level>', 'expected a mapping of node names to '
                             '{ros__parameters: ...}', source)
    params: dict[str, Any] = {}
    for key, entry in data.items():
        if not _node_matches(key, node_name, namespace):
            continue
        if not isinstance(entry, dict) or 'ros__parameters' not in entry:
            raise ParameterError(str(key), "expected a mapping with a 'ros__parameters' key",
                                 source)
        body = entry['ros__parameters']
        if not isinstance(body, dict):
            raise ParameterError(f'{key}.ros__parameters', 'expected a mapping', source)
        params.update(_flatten('', body))
    return params


def check_parameters(values: dict[str, Any], specs: Iterable[ParameterSpec],
                     source: str | None = None) -> dict[str, Any]:
    """Validate a flat dict of parameter values against the specs.

    Unknown names are errors (a misspelt parameter would otherwise be ignored
    silently and the default used). Returns the coerced values.
    """
    by_name = {spec.name: spec for spec in specs}
    checked: dict[str, Any] = {}
    for name, value in values.items():
        if name in ('use_sim_time', 'start_type_description_service'):
            continue  # declared by rclpy itself
        spec = by_name.get(name)
        if spec is None:
            known = ', '.join(sorted(by_name)) or '(none)'
            raise ParameterError(name, f'unknown parameter (known: {known})', source)
        try:
            checked[name] = spec.validate(value)
        except ParameterError as exc:
            raise ParameterError(exc.field, exc.reason, source) from None
    return checked


def check_parameter_files(paths: Sequence[str], node_name: str,
                          specs: Iterable[ParameterSpec], namespace: str = '') -> dict:
    """Validate every parameter file for this node; return the merged values."""
    specs = tuple(specs)
    merged: dict[str, Any] = {}
    for path in paths:
        merged.update(check_parameters(load_parameter_file(path, node_name, namespace),
                                       specs, str(path)))
    return merged


def declare_parameters(node, specs: Iterable[ParameterSpec]) -> types.SimpleNamespace:
    """Declare each parameter once on ``node``; return the validated values.

    Dotted names become attributes with underscores (``limits.max_velocity`` ->
    ``limits_max_velocity``). Raises ParameterError on an invalid value.
    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException

    values = {}
    for spec in specs:
        # Read once at start-up (read_only); our own validation checks the type, so an
        # integer written for a float parameter is accepted (dynamic_typing) and coerced.
        descriptor = ParameterDescriptor(description=spec.description, read_only=True,
                                         dynamic_typing=True)
        if not spec.is_array and spec.element_type in (int, float) and (
                spec.min is not None and spec.max is not None):
            if spec.element_type is float:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(spec.min), to_value=float(spec.max))]
            else:
                descriptor.integer_range = [IntegerRange(
                    from_value=int(spec.min), to_value=int(spec.max), step=1)]
        default = list(spec.default) if spec.is_array else spec.default
        try:
            parameter = node.declare_parameter(spec.name, default, descriptor)
        except InvalidParameterTypeException as exc:
            raise ParameterError(spec.name, f'wrong type: {exc}') from None
        except Exception as exc:  # rclpy raises several types for out-of-range values
            raise ParameterError(spec.name, str(exc)) from None
        value = parameter.value
        if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            value = list(value)
        values[spec.name.replace('.', '_')] = spec.validate(value)
    return types.SimpleNamespace(**values)

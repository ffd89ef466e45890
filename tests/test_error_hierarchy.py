"""Every error class of the packages belongs to the one project hierarchy (ctr_models.errors).

The classes are found by reading the sources (``ast``), so a new error class that derives
from ``ValueError`` or ``Exception`` directly fails here. Bad-input errors stay
``ValueError``s through :class:`ctr_models.errors.CtrInputError`.
"""
from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

from ctr_models.errors import CtrError, CtrInputError, CtrRuntimeError

SRC = Path(__file__).resolve().parents[1] / 'src'


def exception_classes() -> list[tuple[str, str]]:
    """(module, class) of every class in the packages whose bases name an error/exception."""
    found = []
    for path in sorted(SRC.glob('*/*/*.py')):
        if path.parent.name != path.parents[1].name:      # only the package's own modules
            continue
        tree = ast.parse(path.read_text(), str(path))
        for node in tree.body:
            if not isinstance(node, ast.ClassDef):
                continue
            bases = [ast.unparse(b) for b in node.bases]
            if any(b.endswith(('Error', 'Exception', 'Abort')) for b in bases) \
                    or node.name.endswith(('Error', 'Abort')):
                found.append((f'{path.parent.name}.{path.stem}', node.name))
    return found


CLASSES = exception_classes()


def test_the_scan_finds_the_known_errors():
    names = {name for _, name in CLASSES}
    assert {'MechanicsError', 'IKInputError', 'FrameError', 'ParameterError', 'CaseError',
            'JointStateError', 'JointHistoryError', 'BringupError'} <= names


@pytest.mark.parametrize('module, name', CLASSES)
def test_every_error_derives_from_the_project_base(module, name):
    cls = getattr(importlib.import_module(module), name)
    assert issubclass(cls, CtrError), f'{module}.{name} is not a ctr_models.errors.CtrError'
    if issubclass(cls, ValueError):
        assert issubclass(cls, CtrInputError), f'{module}.{name}: bad input is CtrInputError'
    if issubclass(cls, RuntimeError):
        assert issubclass(cls, CtrRuntimeError), f'{module}.{name}: use CtrRuntimeError'


def test_input_errors_stay_value_errors():
    assert issubclass(CtrInputError, ValueError) and issubclass(CtrInputError, CtrError)
    assert issubclass(CtrRuntimeError, RuntimeError) and not issubclass(CtrError, ValueError)

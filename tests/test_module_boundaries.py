"""Nodes borrow nothing from each other: what two nodes share lives in a library module.

(Issue 14: ``sim_amplifier_node`` imported ``driver_node``; the quaternion helpers came from
``ctr_control.ingest``. They now live in ``ctr_hw_can.node_common`` and ``ctr_control.geometry``.)
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
NODE_MODULES = sorted(p for p in SRC.glob('*/*/*_node.py') if p.parent.name == p.parents[1].name)


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            if '.' not in node.module:           # from ctr_hw_can import driver_node
                names.update(f'{node.module}.{alias.name}' for alias in node.names)
    return names


def test_the_nodes_are_found():
    assert {p.stem for p in NODE_MODULES} >= {'driver_node', 'sim_amplifier_node', 'teleop_node',
                                              'sensor_ingest_node', 'shape_service_node'}


@pytest.mark.parametrize('path', NODE_MODULES, ids=lambda p: p.stem)
def test_a_node_imports_no_other_node(path):
    borrowed = sorted(m for m in imported_modules(path)
                      if m.split('.')[-1].endswith('_node') and m.split('.')[-1] != path.stem)
    assert not borrowed, f'{path.stem} imports {borrowed}: move the shared piece to a library'


def test_rotation_helpers_come_from_geometry_not_ingest():
    for path in list(SRC.glob('*/*/*.py')) + list(SRC.glob('*/test/*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module == 'ctr_control.ingest':
                names = {alias.name for alias in node.names}
                assert not {n for n in names if 'quaternion' in n or n == 'RigidTransform'}, \
                    f'{path}: import {sorted(names)} from ctr_control.geometry'

"""Run several nodes of the stack in one process: ``ctr_container --node NAME EXE [ROS ARGS]...``.

The rclpy counterpart of a ROS 2 component container (``component_container``). Each
``--node NAME EXECUTABLE`` is followed by that node's own ``--ros-args`` (``-r __node:=``,
``-r __ns:=``, ``--params-file``), which apply to it alone. The nodes spin in one
executor on one thread (:func:`ctr_common.node_runner.run_nodes`).

Why: on this project's 2-core machine rclpy's per-message cost weighs as much as the
control work. A 1 kHz PoseStamped between two processes cost 28-42 % of a core (publisher
plus subscriber), between two nodes in one executor 14-23 % (``python -m
ctr_common.hop_bench``; ``docs/architecture.md``, "Executors and threads"), and a cycle
triggered by a message of the same thread starts without a wake-up of another process.
``ctr-bringup`` starts the nodes that a bring-up file gives the same ``container:`` this way.

What sharing a process means: the nodes share one thread, so a long callback of one
delays the others' (a container is for nodes whose callbacks are short against the
fastest loop among them); an exception in any callback stops all of them, each through
its ``on_shutdown`` (the node that moves motors, the CAN driver, runs alone for that
reason); a SIGINT stops all of them. The real-time settings of their loop threads then
apply to that one thread, which keeps the highest priority any of them asks for
(:func:`ctr_common.realtime.apply_realtime`).

The executable names are the console scripts of the nodes (``teleop``, ``sensor_ingest``,
...); the node class is the one ``node_main`` module of that script defines.
"""
from __future__ import annotations

from collections.abc import Sequence
import importlib
from importlib.metadata import entry_points
import inspect
import sys

from ctr_common.node_runner import (
    EXIT_CONFIG_ERROR,
    NodeSpec,
    ignore_stop_signals,
    install_stop_handlers,
    run_nodes,
)
from ctr_models.errors import CtrInputError

USAGE = ('usage: ctr_container --node NAME EXECUTABLE [--ros-args ...] '
         '[--node NAME EXECUTABLE [--ros-args ...]] ...')


class ContainerError(CtrInputError):
    """The container's command line names no node, or a node it cannot run."""


def split_nodes(argv: Sequence[str]) -> list[tuple[str, str, list[str]]]:
    """Split ``--node NAME EXECUTABLE ARGS...`` groups into (name, executable, args)."""
    groups: list[tuple[str, str, list[str]]] = []
    args = list(argv)
    i = 0
    if not args or args[0] != '--node':
        raise ContainerError(f'expected --node first, got {args[:1] or "nothing"}; {USAGE}')
    while i < len(args):
        if args[i] != '--node':
            groups[-1][2].append(args[i])
            i += 1
            continue
        if len(args) - i < 3:
            raise ContainerError(f'--node at argument {i + 1} needs NAME and EXECUTABLE; '
                                 f'{USAGE}')
        name, executable = args[i + 1], args[i + 2]
        if name.startswith('-') or executable.startswith('-'):
            raise ContainerError(f'--node {name} {executable}: NAME and EXECUTABLE expected; '
                                 f'{USAGE}')
        groups.append((name, executable, []))
        i += 3
    names = [g[0] for g in groups]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ContainerError(f'node names given twice: {", ".join(repeated)}')
    return groups


def node_class_of(executable: str) -> type:
    """Return the node class behind console script ``executable`` (made by ``node_main``)."""
    scripts = [ep for ep in entry_points(group='console_scripts') if ep.name == executable]
    if not scripts:
        raise ContainerError(f'{executable!r} is not an installed console script (source '
                             'env.sh, or run tools/bootstrap.sh)')
    module_name = getattr(scripts[0].load(), 'node_module', None)
    if module_name is None:
        raise ContainerError(f'{executable!r} ({scripts[0].value}) is not a node of this '
                             'stack (not made by ctr_common.node_runner.node_main)')
    module = importlib.import_module(module_name)
    classes = [cls for _, cls in inspect.getmembers(module, inspect.isclass)
               if cls.__module__ == module_name and hasattr(cls, 'NODE_NAME')
               and hasattr(cls, 'PARAMETERS')]
    if len(classes) != 1:
        raise ContainerError(f'{module_name} (of {executable!r}) defines '
                             f'{len(classes)} node classes; one expected')
    cls = classes[0]
    if any(base.__name__ == 'LifecycleNode' for base in cls.__mro__):
        raise ContainerError(f'{executable!r} is a lifecycle node: it runs in a process of '
                             'its own (ctr-bringup takes it through its states)')
    return cls


def node_specs(argv: Sequence[str]) -> list[NodeSpec]:
    """Return the nodes the command line names, each with its ``--ros-args``, name first."""
    specs = []
    for name, executable, args in split_nodes(argv):
        rest = [a for a in args if a != '--ros-args']
        if any(a.startswith(('__node:=', '__name:=')) for a in rest):
            raise ContainerError(f'node {name}: its name is the one after --node, not a '
                                 '__node remap')
        ros_args = ('--ros-args', '-r', f'__node:={name}', *rest)
        specs.append(NodeSpec(node_class_of(executable), ros_args))
    return specs


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ctr_container``."""
    install_stop_handlers()          # first: a stop during the imports is a stop request
    try:
        args = list(sys.argv[1:] if argv is None else argv)
        try:
            specs = node_specs(args)
        except ContainerError as exc:
            print(f'ctr_container: error: {exc}', file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        return run_nodes(specs, ['ctr_container'])
    finally:
        ignore_stop_signals()


if __name__ == '__main__':
    sys.exit(main())

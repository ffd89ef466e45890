"""Start a node, spin it, and stop it safely: the ``main()`` of every node of the stack.

``run_node(NodeClass)``:

1. validates every ``--params-file`` against ``NodeClass.PARAMETERS`` before
   ``rclpy.init`` (a missing or corrupt file, an unknown, mistyped or
   out-of-range field: one line on stderr naming the file and the field, exit 2);
2. initialises rclpy with its own SIGINT/SIGTERM handlers, so the node can still
   publish while it stops;
3. spins until a signal arrives or a callback raises;
4. calls ``node.on_shutdown()`` (where a node that moves motors commands zero
   velocity and disables drives) *before* destroying the node; an exception in a
   callback stops motion first (the same hook) and is reported second (exit 1).
"""
from __future__ import annotations

from collections.abc import Sequence
import signal
import sys
import threading
import traceback

from ctr_common.params import ParameterError, check_parameter_files

EXIT_OK = 0
EXIT_RUNTIME_ERROR = 1
EXIT_CONFIG_ERROR = 2


def ros_arguments(argv: Sequence[str]) -> tuple[list[str], str | None, str]:
    """Return (parameter files, remapped node name, namespace) from ``--ros-args``."""
    files: list[str] = []
    name = None
    namespace = ''
    in_ros_args = False
    args = list(argv)
    for i, arg in enumerate(args):
        if arg == '--ros-args':
            in_ros_args = True
        elif arg == '--':
            in_ros_args = False
        elif in_ros_args and arg == '--params-file' and i + 1 < len(args):
            files.append(args[i + 1])
        elif in_ros_args and arg in ('-r', '--remap') and i + 1 < len(args):
            rule = args[i + 1]
            if rule.startswith('__node:=') or rule.startswith('__name:='):
                name = rule.split(':=', 1)[1]
            elif rule.startswith('__ns:='):
                namespace = rule.split(':=', 1)[1]
    return files, name, namespace


def make_executor():
    """Return the executor the nodes spin in: rclpy's EventsExecutor by default.

    Measured here with one empty 1 kHz timer: the SingleThreadedExecutor used 43 % of a
    core, the EventsExecutor 9 %; with seven nodes on two cores that difference decides
    whether the 1 kHz and motor loops keep their periods. ``CTR_EXECUTOR=single`` selects
    the SingleThreadedExecutor.
    """
    import os

    from rclpy.executors import SingleThreadedExecutor
    if os.environ.get('CTR_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor()
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor()
    return EventsExecutor()


def _error(node_name: str, message: str) -> None:
    print(f'{node_name}: error: {message}', file=sys.stderr, flush=True)


def run_node(node_class, args: Sequence[str] | None = None) -> int:
    """Run ``node_class()`` until SIGINT/SIGTERM; return the process exit status.

    ``node_class`` has a ``NODE_NAME`` and a ``PARAMETERS`` tuple of
    :class:`ctr_common.params.ParameterSpec`, and its constructor takes no
    arguments (it calls ``declare_parameters`` itself).
    """
    argv = list(sys.argv if args is None else args)
    files, remapped, namespace = ros_arguments(argv)
    node_name = remapped or node_class.NODE_NAME
    try:
        check_parameter_files(files, node_name, getattr(node_class, 'PARAMETERS', ()),
                              namespace)
    except ParameterError as exc:
        _error(node_name, str(exc))
        return EXIT_CONFIG_ERROR

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl rejects malformed --ros-args
        _error(node_name, f'rclpy.init failed: {exc}')
        return EXIT_CONFIG_ERROR

    stop = threading.Event()

    def request_stop(signum, _frame):
        stop.set()

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    status = EXIT_OK
    try:
        node = node_class()
        executor = make_executor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
    except ParameterError as exc:
        _error(node_name, str(exc))
        status = EXIT_CONFIG_ERROR
    except Exception:
        # Stop motion first (on_shutdown below), explain second.
        status = EXIT_RUNTIME_ERROR
        failure = traceback.format_exc()
    finally:
        if node is not None:
            _shutdown_node(node, node_name)
        if status == EXIT_RUNTIME_ERROR:
            _error(node_name, f'stopped after an exception in a callback:\n{failure}')
        if rclpy.ok():
            rclpy.shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status


def _shutdown_node(node, node_name: str) -> None:
    hook = getattr(node, 'on_shutdown', None)
    if hook is not None:
        try:
            hook()
        except Exception:
            _error(node_name, f'on_shutdown failed:\n{traceback.format_exc()}')
    try:
        node.destroy_node()
    except Exception:
        pass

"""Start a node, spin it, and stop it safely: the ``main()`` of every node of the stack.

``run_node(NodeClass)``:

1. validates every ``--params-file`` against ``NodeClass.PARAMETERS`` before
   ``rclpy.init`` (a missing or corrupt file, an unknown, mistyped or
   out-of-range field: one line on stderr naming the file and the field, exit 2);
2. initialises rclpy without its signal handlers: SIGINT, SIGTERM and SIGHUP only
   request a stop (:func:`install_stop_handlers`), so the node can still publish
   while it stops;
3. spins until a stop is requested or a callback raises;
4. calls ``node.on_shutdown()`` (where a node that moves motors commands zero
   velocity and disables drives) *before* destroying the node; an exception in a
   callback stops motion first (the same hook) and is reported second (exit 1).

The stop handlers are installed once and stay for the life of the process: a second
Ctrl-C, or the supervisor's SIGINT arriving while the node is already stopping, is
noted and changes nothing. (Python's own SIGINT handler raises ``KeyboardInterrupt``
wherever the main thread happens to be; raised inside a callback that the C++
EventsExecutor runs, it aborts the process with ``Fatal Python error: Aborted``, and
raised after the handlers were restored it kills the node before ``on_shutdown``.)
Console scripts call :func:`node_main`, which installs the handlers *before* the node
module and its heavy imports load, so a signal during start-up is a stop request too.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import importlib
import os
import signal
import sys
import threading
import time
import traceback

from ctr_common.gc_control import GcPauseMonitor, freeze_startup_objects, unfreeze_objects
from ctr_common.params import ParameterError, check_parameter_files

EXIT_OK = 0
EXIT_RUNTIME_ERROR = 1
EXIT_CONFIG_ERROR = 2


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_stop_request: threading.Event | None = None


def install_stop_handlers() -> threading.Event:
    """Make SIGINT, SIGTERM and SIGHUP set (and only set) the returned event.

    Idempotent: every call returns the same event. The handlers are never restored:
    in a node's process the first signal starts the shutdown path and any later one
    must not interrupt it.
    """
    global _stop_request
    if _stop_request is None:
        _stop_request = threading.Event()
        event = _stop_request

        def request_stop(signum, _frame):
            if event.is_set():
                _note(f'{signal.Signals(signum).name} while stopping: ignored')
            event.set()

        for sig in STOP_SIGNALS:
            signal.signal(sig, request_stop)
        # ctr-bringup starts its nodes with these signals blocked (a signal that arrives
        # before this point stays pending instead of killing the interpreter): a pending
        # one is delivered now, to the handler above.
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    return _stop_request


def ignore_stop_signals() -> None:
    """Ignore stop signals from now on: the node has stopped, the interpreter is exiting.

    Python's finalisation puts Python-level handlers back to SIG_DFL (but leaves SIG_IGN
    alone), so a SIGINT arriving while the interpreter tears down would otherwise kill
    an already cleanly stopped process with status -2.
    """
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def _note(text: str) -> None:
    # os.write: safe inside a signal handler (print may be re-entered on a buffered stream)
    try:
        os.write(2, f'[{os.getpid()}] {text}\n'.encode())
    except OSError:
        pass


def node_main(module: str) -> Callable[[], int]:
    """Return the console-script entry point of the node module ``module``.

    The entry point installs the stop handlers first, then imports ``module`` (numba,
    casadi and the models take seconds to import) and returns its ``main()``.
    """
    def main() -> int:
        install_stop_handlers()
        try:
            return importlib.import_module(module).main()
        finally:
            ignore_stop_signals()
    main.__qualname__ = main.__name__ = f'main_of_{module.rsplit(".", 1)[-1]}'
    main.node_module = module           # ctr_common.container finds the node class by it
    return main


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


def make_executor(kind: str | None = None):
    """Return the executor the nodes spin in: rclpy's EventsExecutor by default.

    Measured here with one empty 1 kHz timer: the SingleThreadedExecutor used 43 % of a
    core, the EventsExecutor 9 %; with seven nodes on two cores that difference decides
    whether the 1 kHz and motor loops keep their periods. ``CTR_EXECUTOR=single`` selects
    the SingleThreadedExecutor, and so does ``kind='single'`` (a node class's ``EXECUTOR``:
    the EventsExecutor does not run coroutine callbacks, which a service that waits for
    messages needs; such a node has no fast loop).
    """
    from rclpy.executors import SingleThreadedExecutor
    if (kind or os.environ.get('CTR_EXECUTOR', 'events')) == 'single':
        return SingleThreadedExecutor()
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor()
    return EventsExecutor()


def _error(node_name: str, message: str) -> None:
    print(f'{node_name}: error: {message}', file=sys.stderr, flush=True)


@dataclass(frozen=True)
class NodeSpec:
    """One node to run: its class and its ``--ros-args`` (remaps, parameter files)."""

    node_class: type
    ros_args: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The node's name after ``-r __node:=`` (else its class's ``NODE_NAME``)."""
        return ros_arguments(self.ros_args)[1] or self.node_class.NODE_NAME


def run_node(node_class, args: Sequence[str] | None = None) -> int:
    """Run ``node_class()`` until SIGINT/SIGTERM/SIGHUP; return the process exit status.

    ``node_class`` has a ``NODE_NAME`` and a ``PARAMETERS`` tuple of
    :class:`ctr_common.params.ParameterSpec`, and its constructor takes no
    positional arguments (it calls ``declare_parameters`` itself).
    """
    argv = list(sys.argv if args is None else args)
    return run_nodes([NodeSpec(node_class, tuple(argv))], argv, per_node_arguments=False)


def run_nodes(specs: Sequence[NodeSpec], init_args: Sequence[str],
              per_node_arguments: bool = True) -> int:
    """Run the nodes of ``specs`` in this process, in one executor; return the exit status.

    Every node's parameter files are checked before ``rclpy.init``. With
    ``per_node_arguments`` each node gets its own ``--ros-args`` (``cli_args``: its name,
    namespace and parameter files apply to it alone: a container, :mod:`ctr_common.container`);
    otherwise they are the process's (``init_args``). The nodes are constructed in order
    and shut down in reverse order (``on_shutdown``, then destroyed); an exception in any
    callback stops every node of the process that way (exit 1).
    """
    stop = install_stop_handlers()
    label = ', '.join(spec.name for spec in specs)
    try:
        for spec in specs:
            files, _, namespace = ros_arguments(spec.ros_args)
            check_parameter_files(files, spec.name, getattr(spec.node_class, 'PARAMETERS', ()),
                                  namespace)
        kind = executor_kind(spec.node_class for spec in specs)
    except ParameterError as exc:
        _error(label, str(exc))
        return EXIT_CONFIG_ERROR

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=list(init_args), signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl rejects malformed --ros-args
        _error(label, f'rclpy.init failed: {exc}')
        return EXIT_CONFIG_ERROR

    nodes: list = []
    status = EXIT_OK
    gc_monitor = None
    try:
        if stop.is_set():               # stopped while importing or initialising
            return EXIT_OK
        for spec in specs:
            kwargs = {'cli_args': list(spec.ros_args)} if per_node_arguments else {}
            nodes.append((spec.name, spec.node_class(**kwargs)))
        executor = make_executor(kind)
        for _, node in nodes:
            executor.add_node(node)
        gc_monitor = _keep_collector_out_of_loops(label)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        _drain(executor, max(getattr(spec.node_class, 'DRAIN_ON_STOP_S', 0.0)
                             for spec in specs))
    except ParameterError as exc:
        _error(label, str(exc))
        status = EXIT_CONFIG_ERROR
    except Exception:
        # Stop motion first (on_shutdown below), explain second.
        status = EXIT_RUNTIME_ERROR
        failure = traceback.format_exc()
    finally:
        for name, node in reversed(nodes):
            _shutdown_node(node, name)
        if gc_monitor is not None:
            gc_monitor.remove()
            print(f'{label}: garbage collector while running: '
                  f'{gc_monitor.pauses().describe()}', file=sys.stderr, flush=True)
        # The nodes have stopped (motion first): the start-up objects go back to the
        # collector, and the garbage frozen with them (rclpy objects in reference cycles) is
        # freed now, before rclpy's shutdown, not by the interpreter's teardown after it. Kept
        # frozen to the end, 2 of 32 smoke runs had a node hang on exit until it was killed;
        # 0 of 64 when the freeze still collected first.
        unfreeze_objects()
        if status == EXIT_RUNTIME_ERROR:
            _error(label, f'stopped after an exception in a callback:\n{failure}')
        rclpy.try_shutdown()
    return status


def executor_kind(node_classes) -> str | None:
    """Return the executor kind the node classes need in common (``EXECUTOR``; None: default).

    Raises ParameterError when they differ: nodes that share a process share its executor.
    """
    kinds = {getattr(cls, 'NODE_NAME', cls.__name__): getattr(cls, 'EXECUTOR', None)
             for cls in node_classes}
    if len(set(kinds.values())) > 1:
        raise ParameterError('EXECUTOR', 'nodes that need different executors cannot share '
                             'a process: ' + ', '.join(f'{n} {k or "events"}'
                                                       for n, k in kinds.items()))
    return next(iter(kinds.values()), None)


def _drain(executor, duration_s: float) -> None:
    """Handle what arrived before the stop for ``duration_s`` more (a node's last inputs).

    The CAN driver sets ``DRAIN_ON_STOP_S``: teleop's final zero-velocity set point may sit
    in its subscription's queue when the stop arrives; handled here, it is the set point the
    driver ramps down from, not the one before it.
    """
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=min(0.005, max(0.0, end - time.monotonic())))


def _keep_collector_out_of_loops(label: str) -> GcPauseMonitor:
    """Freeze the start-up objects (unless ``CTR_GC_FREEZE=0``) and time the collections.

    A full collection of an unfrozen node's objects holds the GIL for tens of ms
    (:mod:`ctr_common.gc_control`), longer than the command watchdog's 50 ms once the
    machine is loaded. ``CTR_GC_FREEZE=0`` keeps CPython's default, for comparisons.
    """
    if os.environ.get('CTR_GC_FREEZE', '1') != '0':
        freeze_startup_objects()
    else:
        print(f'{label}: CTR_GC_FREEZE=0: start-up objects not frozen', file=sys.stderr,
              flush=True)
    return GcPauseMonitor().install()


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

"""Bring up the stack without ros2 launch: ``ctr-bringup [--smoke] [--config FILE]``.

There is no ``launch`` on PyPI, so this small supervisor starts the nodes listed
in a bring-up file (``config/bringup.yaml``) as child processes, each with
``--ros-args --params-file``, and watches them:

- normal run: until SIGINT/SIGTERM; if any node exits, every other node is
  stopped (a control stack missing one of its nodes must not keep moving) and
  the supervisor exits non-zero naming the node;
- ``--smoke``: waits until each listed topic has delivered messages and each
  listed service has answered a call, optionally until the robot's true tip tracks the
  goal (``tracking``) and no status of the listed nodes is in error (``diagnostics_ok``),
  prints that exchange, stops the nodes with SIGINT and checks that each exited
  cleanly. Exit 0 only if all of it held.

Nodes start one at a time, in file order: each must publish its first /diagnostics
before the next starts. A node marked ``lifecycle: true`` (a ROS 2 managed node: the CAN
driver) is then taken through its lifecycle by the standard services of lifecycle_msgs
(``<node>/get_state``, ``<node>/change_state``): configure, then activate; a refused
transition stops the bring-up, naming the node (the node logs why).

Nodes given the same ``container: NAME`` run in one process (``ctr_container``, one
executor: ``ctr_common.container``), started when the first of them is reached; each still
reports up on its own, and the process is signalled once at the stop. A ``stop_last`` or
``lifecycle`` node (the hardware driver) runs in a process of its own.

``namespace: /robot_a`` in the bring-up file, or ``--namespace /robot_a`` (which wins), puts
every node, the probe and the smoke checks under that namespace (``-r __ns:=``): the nodes use
relative names, so a second robot's stack runs beside the first one without crossing. The
global ``/diagnostics`` stays global; each node prefixes its status names with its namespace
(``robot_a/can_motor_driver: driver``), and the probe keeps only its own namespace's.

Stopping (Ctrl-C, SIGTERM or SIGHUP to the supervisor, or the end of a smoke run) is
ordered and idempotent:

- each node runs in a process group of its own, so the terminal's Ctrl-C (SIGINT to the
  foreground process group) reaches the supervisor only, which then stops the nodes;
- the nodes get SIGINT in two waves: first every node not marked ``stop_last``, then,
  once those have exited, the ``stop_last`` ones (the hardware driver): teleop's final
  zero-velocity set point reaches a driver that is still listening, and the driver's
  ramp to zero and disable happen last; a lifecycle node that is active is deactivated
  (ramp to zero, drives disabled) just before its signal;
- a node is signalled once; one that has not exited ``stop_timeout_s`` later is killed
  (SIGKILL), which is reported and makes the run's status non-zero;
- children start with SIGINT/SIGTERM/SIGHUP blocked, and each node unblocks them once its
  own stop handlers are in place (``ctr_common.node_runner``): a signal during a node's
  start-up is held until then rather than killing the interpreter half-initialised.

Every node's exit status is reported; any non-zero one (or a node that exited by itself
while the stack ran) makes the supervisor's status non-zero.

On a full ROS 2 install the same nodes start with ``ros2 run <pkg> <exe>``.
"""
from __future__ import annotations

import argparse
import collections
from collections.abc import Sequence
from dataclasses import dataclass, replace
import importlib
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback

import yaml

from ctr_common.paths import config_dir
from ctr_models.errors import CtrRuntimeError
from ctr_models.yaml_util import safe_load as yaml12_load

CONFIG_DIR = config_dir()          # ctr_common.paths: $CTR_CONFIG_DIR, else the source tree's
DEFAULT_CONFIG = CONFIG_DIR / 'bringup.yaml'


class BringupError(CtrRuntimeError):
    """The bring-up file is invalid or a node could not be started."""


@dataclass(frozen=True)
class NodeEntry:
    """One node to start: its name, executable and parameter file."""

    name: str
    executable: str
    params_files: tuple[Path, ...] = ()   # in order: a later file overrides an earlier one
    stop_last: bool = False     # signalled only once every other node has exited
    lifecycle: bool = False     # a managed node: configured and activated after it is up
    namespace: str = ''         # '' (the root namespace) or '/robot_a'
    container: str = ''         # nodes with the same container run in one process


NAMESPACE = re.compile(r'(/[A-Za-z_][A-Za-z0-9_]*)+')
CONTAINER = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')
TRANSITION_TIMEOUT_S = 120.0    # configure: every drive by SDO on a loaded machine
# The smoke's rate check judges statuses sent at least this long after its own fast
# subscriptions ended (statuses come every 1 s and cover the second before), waiting at most
# RATE_WAIT_S for the windows it averages.
RATE_WINDOW_S = 1.2
RATE_WAIT_S = 15.0


def normalize_namespace(namespace: str, where: str = 'namespace') -> str:
    """Return ``namespace`` as '' (root) or '/a/b'; raise BringupError if it is not valid."""
    text = str(namespace).strip()
    if text in ('', '/'):
        return ''
    text = '/' + text.strip('/')
    if not NAMESPACE.fullmatch(text):
        raise BringupError(f'{where}: {namespace!r} is not a ROS namespace (names of letters, '
                           'digits and _ separated by /, not starting with a digit)')
    return text


def with_namespace(nodes: Sequence[NodeEntry], namespace: str) -> list[NodeEntry]:
    """Return ``nodes`` put under ``namespace`` (validated; '' is the root namespace)."""
    namespace = normalize_namespace(namespace, '--namespace')
    return [replace(n, namespace=namespace) for n in nodes]


@dataclass(frozen=True)
class Expectation:
    """A smoke check: a topic that must deliver messages, or a service that must answer."""

    kind: str          # 'topic' or 'service'
    name: str
    type_name: str     # e.g. 'geometry_msgs/msg/PoseStamped'
    count: int = 1
    request: dict | None = None


@dataclass(frozen=True)
class RateCheck:
    """Smoke check of loop rates: each listed status's window rate against its configured one.

    The statuses carry ``rate_in_window_hz`` and ``rate_configured_hz``. With ``enforce``
    false the check is printed but does not fail the run (the stack does not yet keep its
    rates on every machine: docs/architecture.md, "Open problems"). Listed statuses are left
    out of ``diagnostics_ok``: their level is the rate's, judged here.
    """

    statuses: tuple[str, ...]
    min_fraction: float = 0.95
    enforce: bool = True
    windows: int = 5          # consecutive 1 s windows averaged: the rate over 5 s
    report_only: tuple[str, ...] = ()   # of ``statuses``: printed, never failing the run

    def enforced(self, name: str) -> bool:
        """Whether a loop below its rate fails the smoke."""
        return self.enforce and name not in self.report_only


def load_bringup(path: Path) -> tuple[list[NodeEntry], list[Expectation], dict | None,
                                      list[str], RateCheck | None]:
    """Parse a bring-up file; raise BringupError naming the offending field."""
    try:
        data = yaml12_load(path.read_text(encoding='utf-8'))
    except FileNotFoundError:
        raise BringupError(f'bring-up file {path} does not exist') from None
    except yaml.YAMLError as exc:
        raise BringupError(f'{path}: invalid YAML: {exc}') from None
    if not isinstance(data, dict) or not isinstance(data.get('nodes'), list):
        raise BringupError(f"{path}: expected a mapping with a 'nodes' list")
    namespace = normalize_namespace(data.get('namespace') or '', f'{path}: namespace')
    nodes = []
    for i, entry in enumerate(data['nodes']):
        where = f'{path}: nodes[{i}]'
        if not isinstance(entry, dict) or not {'name', 'executable'} <= entry.keys():
            raise BringupError(f"{where}: needs 'name' and 'executable'")
        params_paths = _params_files(entry, where, path.parent)
        flags = {}
        for key in ('stop_last', 'lifecycle'):
            flags[key] = entry.get(key, False)
            if not isinstance(flags[key], bool):
                raise BringupError(f'{where}.{key}: expected true or false, got '
                                   f'{flags[key]!r}')
        container = entry.get('container', '')
        if not isinstance(container, str) or (container and not CONTAINER.fullmatch(container)):
            raise BringupError(f'{where}.container: expected a name of letters, digits and _, '
                               f'got {container!r}')
        if container and (flags['stop_last'] or flags['lifecycle']):
            raise BringupError(f'{where}.container: a stop_last or lifecycle node (the '
                               'hardware driver) runs in a process of its own')
        nodes.append(NodeEntry(str(entry['name']), str(entry['executable']), params_paths,
                               namespace=namespace, container=container, **flags))
    names = [n.name for n in nodes]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise BringupError(f'{path}: nodes: names given twice: {", ".join(repeated)}')
    checks = []
    smoke = data.get('smoke') or {}
    for kind, key in (('topic', 'topics'), ('service', 'services')):
        for i, entry in enumerate(smoke.get(key) or []):
            if not isinstance(entry, dict) or not {'name', 'type'} <= entry.keys():
                raise BringupError(f"{path}: smoke.{key}[{i}]: needs 'name' and 'type'")
            checks.append(Expectation(kind, entry['name'], entry['type'],
                                      int(entry.get('count', 1)), entry.get('request')))
    tracking = smoke.get('tracking')
    if tracking is not None and (not isinstance(tracking, dict) or
                                 not {'actual', 'goal', 'within_m', 'hold_s'} <= tracking.keys()):
        raise BringupError(f"{path}: smoke.tracking: needs 'actual', 'goal', 'within_m', "
                           "'hold_s'")
    diagnostics_ok = [str(n) for n in smoke.get('diagnostics_ok') or []]
    return nodes, checks, tracking, diagnostics_ok, _rate_check(path, smoke.get('rates'))


ENV_NAME = re.compile(r'[A-Z_][A-Z0-9_]*')


def load_environment(path: Path) -> dict[str, str]:
    """Return the bring-up file's ``environment`` mapping (variables for every node).

    Raise BringupError naming the entry when a name is not an environment variable's or a
    value is not a scalar.
    """
    try:
        data = yaml12_load(path.read_text(encoding='utf-8'))
    except (FileNotFoundError, yaml.YAMLError) as exc:
        raise BringupError(f'{path}: cannot read: {exc}') from None
    environment = (data or {}).get('environment') or {}
    if not isinstance(environment, dict):
        raise BringupError(f'{path}: environment: expected a mapping of NAME: value')
    result = {}
    for name, value in environment.items():
        if not isinstance(name, str) or not ENV_NAME.fullmatch(name):
            raise BringupError(f'{path}: environment: {name!r} is not a variable name '
                               '(upper-case letters, digits and _)')
        if isinstance(value, (dict, list)) or value is None:
            raise BringupError(f'{path}: environment.{name}: expected a single value, got '
                               f'{value!r}')
        result[name] = str(value).lower() if isinstance(value, bool) else str(value)
    return result


def apply_environment(environment: dict[str, str]) -> list[str]:
    """Set each variable for this process and its nodes unless the caller already set it.

    Return one line per variable saying which value holds and where it came from.
    """
    lines = []
    for name, value in environment.items():
        if name in os.environ:
            lines.append(f'{name}={os.environ[name]} (from the caller\'s environment; the '
                         f'bring-up file says {value})')
        else:
            os.environ[name] = value
            lines.append(f'{name}={value} (from the bring-up file)')
    return lines


def _params_files(entry: dict, where: str, base: Path) -> tuple[Path, ...]:
    """``params_file: F`` or ``params_files: [F, overlay, ...]`` (relative to ``base``)."""
    if 'params_file' in entry and 'params_files' in entry:
        raise BringupError(f"{where}: give 'params_file' or 'params_files', not both")
    key = 'params_files' if 'params_files' in entry else 'params_file'
    given = entry.get(key)
    if given is None:
        return ()
    names = given if key == 'params_files' else [given]
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
        raise BringupError(f'{where}.{key}: expected a file name or a list of them, '
                           f'got {given!r}')
    paths = tuple(base / n for n in names)
    for p in paths:
        if not p.is_file():
            raise BringupError(f'{where}.{key}: {p} does not exist')
    return paths


def _rate_check(path: Path, spec) -> RateCheck | None:
    if spec is None:
        return None
    where = f'{path}: smoke.rates'
    if not isinstance(spec, dict) or not isinstance(spec.get('statuses'), list) \
            or not spec['statuses']:
        raise BringupError(f"{where}: needs a non-empty 'statuses' list")
    fraction = spec.get('min_fraction', 0.95)
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) \
            or not 0 < fraction <= 1:
        raise BringupError(f'{where}.min_fraction: expected a number in (0, 1], got {fraction!r}')
    enforce = spec.get('enforce', True)
    if not isinstance(enforce, bool):
        raise BringupError(f'{where}.enforce: expected true or false, got {enforce!r}')
    windows = spec.get('windows', 5)
    if isinstance(windows, bool) or not isinstance(windows, int) or not 1 <= windows <= 30:
        raise BringupError(f'{where}.windows: expected a whole number in [1, 30], '
                           f'got {windows!r}')
    statuses = tuple(str(n) for n in spec['statuses'])
    report_only = spec.get('report_only', [])
    if not isinstance(report_only, list) or not set(map(str, report_only)) <= set(statuses):
        raise BringupError(f'{where}.report_only: expected a list of names from statuses, '
                           f'got {report_only!r}')
    return RateCheck(statuses, float(fraction), enforce, windows,
                     tuple(str(n) for n in report_only))


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _child_setup() -> None:
    """In the child, before exec: stop signals held until the node handles them.

    The node unblocks them once its stop handlers are installed; a signal that arrives
    earlier is kept pending instead of raising KeyboardInterrupt in a half-started
    interpreter. The child also gets SIGINT (a clean stop) if the supervisor dies.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        import ctypes
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(1, signal.SIGINT)   # PR_SET_PDEATHSIG
    except OSError:
        pass


def describe_exit(code: int) -> str:
    """Say what an exit status means: clean, an error status, or killed by a signal."""
    if code == 0:
        return 'status 0 (clean)'
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f'signal {-code}'
        return f'status {code} (killed by {name})'
    return f'status {code} (error)'


def namespaced_params_file(path: Path, name: str, namespace: str, directory: Path) -> Path:
    """Copy parameter file ``path`` into ``directory`` with its node keys fully qualified.

    rcl applies a file's ``haptic_sim:`` section to the node ``/haptic_sim`` only, not to
    ``/robot_a/haptic_sim``; the copy names the section ``/robot_a/haptic_sim:`` (only
    top-level keys ``name:`` and ``/name:`` change; ``/**`` patterns already match).
    """
    pattern = re.compile(rf'^/?{re.escape(name)}:(?=\s|$)', re.MULTILINE)
    text = pattern.sub(f'{namespace}/{name}:', path.read_text(encoding='utf-8'))
    target = directory / f'{namespace.strip("/").replace("/", "_")}_{name}_{path.name}'
    index = 1
    while target.exists():           # two files of one node with the same base name
        target = target.with_name(f'{index}_{target.name}')
        index += 1
    target.write_text(text, encoding='utf-8')
    return target


def _executable(name: str, what: str) -> str:
    exe = shutil.which(name)
    if exe is None:
        raise BringupError(f'{what}: executable {name!r} is not on PATH (source env.sh, or run '
                           'tools/bootstrap.sh)')
    return exe


def _ros_args(entry: NodeEntry, params_dir: Path | None) -> list[str]:
    """Return the node's namespace and parameter-file arguments (after ``--ros-args``)."""
    args = []
    files = entry.params_files
    if entry.namespace:
        args += ['-r', f'__ns:={entry.namespace}']
        files = [namespaced_params_file(f, entry.name, entry.namespace, params_dir)
                 for f in files]
    for params in files:
        args += ['--params-file', str(params)]
    return args


def _command(entry: NodeEntry, params_dir: Path | None = None) -> list[str]:
    exe = _executable(entry.executable, f'node {entry.name}')
    return [exe, '--ros-args', '-r', f'__node:={entry.name}', *_ros_args(entry, params_dir)]


def _container_command(members: Sequence[NodeEntry], params_dir: Path | None = None
                       ) -> list[str]:
    """``ctr_container --node NAME EXE --ros-args ...`` for the nodes of one container."""
    cmd = [_executable('ctr_container', f'container {members[0].container}')]
    for entry in members:
        _executable(entry.executable, f'node {entry.name}')      # installed: named if not
        cmd += ['--node', entry.name, entry.executable, '--ros-args',
                *_ros_args(entry, params_dir)]
    return cmd


class Supervisor:
    """Start, watch and stop the node processes."""

    def __init__(self, nodes: Sequence[NodeEntry], stop_requested: threading.Event | None = None,
                 stop_timeout_s: float = 15.0):
        self.nodes = list(nodes)
        self.processes: dict[str, subprocess.Popen] = {}
        self.stop_requested = stop_requested or threading.Event()
        self.stop_timeout_s = stop_timeout_s
        self.killed: list[str] = []
        self.probe = None       # the DiagnosticsWatch given to start(): lifecycle calls
        self._stopped: set[str] = set()     # signalled once (stop() is idempotent)
        self._params_dir: Path | None = None   # namespaced copies of the parameter files
        self._clients: dict[str, object] = {}   # service name -> the probe's client

    def should_stop(self) -> bool:
        """Return True once a stop was requested or a node has exited."""
        return self.stop_requested.is_set() or bool(self.exited())

    def members(self, entry: NodeEntry) -> list[NodeEntry]:
        """Return the nodes sharing ``entry``'s process: its container's, in file order."""
        if not entry.container:
            return [entry]
        return [n for n in self.nodes if n.container == entry.container]

    def start(self, probe=None, ready_timeout_s: float = 60.0) -> None:
        """Start the nodes in file order; raise BringupError if one cannot be started.

        With a ``probe`` (a :class:`DiagnosticsWatch`), each node must publish its first
        /diagnostics (which it does once constructed and spinning) before the next one
        starts: heavy start-ups (numba kernels, model files) then do not starve the
        deadline loops of nodes already running, and a node that dies while starting is
        named at once.
        """
        for entry in self.nodes:
            if self.stop_requested.is_set():
                print('[bringup] stop requested: not starting the remaining nodes', flush=True)
                return
            if entry.namespace and self._params_dir is None:
                self._params_dir = Path(tempfile.mkdtemp(prefix='ctr-bringup-params-'))
            members = self.members(entry)
            if entry.name in self.processes:        # started with its container's first node
                process = self.processes[entry.name]
            else:
                command = (_container_command(members, self._params_dir) if entry.container
                           else _command(entry, self._params_dir))
                process = subprocess.Popen(command, env=os.environ.copy(),
                                           stdin=subprocess.DEVNULL, process_group=0,
                                           preexec_fn=_child_setup)
                for member in members:
                    self.processes[member.name] = process
                    where = f' in container {entry.container}' if entry.container else ''
                    print(f'[bringup] started {member.name} (pid {process.pid}){where}',
                          flush=True)
            if probe is not None:
                self.probe = probe
                # a container constructs all its nodes before any of them spins
                self._wait_ready(probe, entry.name, process, ready_timeout_s * len(members))
                if entry.lifecycle and not self.stop_requested.is_set():
                    self._bring_to_active(probe, entry.name, process)

    def _call(self, probe, srv_type, service: str, request, process, timeout_s: float,
              stoppable: bool = False):
        """Call ``service`` from the probe; None on a timeout or if ``process`` exited.

        One client per service for the supervisor's life (a new client's first request can
        be lost while discovery settles, even once the service reads as ready: seen here).
        ``stoppable``: also give up (None) once a stop is requested (while starting).
        """
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = probe.node.create_client(srv_type, service)

        def give_up() -> bool:
            return (time.monotonic() > deadline or process.poll() is not None
                    or (stoppable and self.stop_requested.is_set()))
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if give_up():
                return None
            probe.spin_once(0.05)
        future = client.call_async(request)
        while not future.done():
            if give_up():
                client.remove_pending_request(future)
                return None
            probe.spin_once(0.05)
        return future.result()

    def lifecycle_state(self, probe, name: str, process, timeout_s: float = 10.0,
                        stoppable: bool = False) -> str | None:
        """Return the lifecycle state's label of node ``name`` (``<name>/get_state``).

        Asked again every 2 s until ``timeout_s`` (a request can be lost; asking is harmless);
        None when the node did not answer (busy in a transition, or gone).
        """
        from lifecycle_msgs.srv import GetState

        deadline = time.monotonic() + timeout_s
        while True:
            response = self._call(probe, GetState, f'{name}/get_state', GetState.Request(),
                                  process, min(2.0, max(0.1, deadline - time.monotonic())),
                                  stoppable)
            if response is not None:
                return response.current_state.label
            if time.monotonic() >= deadline or process.poll() is not None or (
                    stoppable and self.stop_requested.is_set()):
                return None

    # (start, in transition, goal) state of each transition the supervisor takes
    TRANSITION_STATES = {1: ('unconfigured', 'configuring', 'inactive'),      # configure
                         3: ('inactive', 'activating', 'active'),             # activate
                         4: ('active', 'deactivating', 'inactive')}           # deactivate

    def change_state(self, probe, name: str, process, transition: int,
                     timeout_s: float = TRANSITION_TIMEOUT_S,
                     stoppable: bool = False) -> bool | None:
        """Take ``transition`` (lifecycle_msgs/Transition id); None: no answer in time.

        Without an answer within 5 s the node's state decides: the goal state is success,
        the transition's own state (or no answer: the node is busy in it) means wait, the
        start state means the request was lost: sent again (at most 3 times).
        """
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        start, during, goal = self.TRANSITION_STATES[transition]
        request = ChangeState.Request(transition=Transition(id=transition))
        deadline = time.monotonic() + timeout_s
        sends = 0
        while time.monotonic() < deadline and process.poll() is None:
            if stoppable and self.stop_requested.is_set():
                return None
            if sends < 3:
                sends += 1
                response = self._call(probe, ChangeState, f'{name}/change_state', request,
                                      process, min(5.0, deadline - time.monotonic()),
                                      stoppable)
                if response is not None and response.success:
                    return True
            state = self.lifecycle_state(probe, name, process, 2.0, stoppable)
            if state == goal:
                return True
            if response is not None and not response.success and state != during:
                return False                    # refused (the node logged why)
            if state == start and sends < 3:
                print(f'[bringup] {name}: no answer to the transition, still {start}: '
                      'sending it again', flush=True)
                continue
            sends = 3                           # in the transition, or busy: wait for it
            probe.spin_once(0.1)
        return None

    def _bring_to_active(self, probe, name: str, process) -> None:
        """Configure (if unconfigured) and activate (if inactive) the lifecycle node ``name``."""
        from lifecycle_msgs.msg import Transition

        state = self.lifecycle_state(probe, name, process, 30.0, stoppable=True)
        for label, transition, word in (
                ('unconfigured', Transition.TRANSITION_CONFIGURE, 'configure'),
                ('inactive', Transition.TRANSITION_ACTIVATE, 'activate')):
            if state != label:
                continue
            print(f'[bringup] {name}: lifecycle {word}', flush=True)
            ok = self.change_state(probe, name, process, transition, stoppable=True)
            if self.stop_requested.is_set():
                return                          # stopping: stop() deactivates if needed
            if ok:
                # a successful transition ends in its goal state (the node said so, or its
                # state read as the goal): asking again would only add a wait that a node
                # busy on a loaded machine may not answer in time (a CI run: 10 s unanswered
                # after a configure that had succeeded)
                state = self.TRANSITION_STATES[transition][2]
                continue
            state = self.lifecycle_state(probe, name, process)
            raise BringupError(f'node {name}: lifecycle {word} '
                               f'{"refused" if ok is False else "not answered"} (now '
                               f'{state or "unknown"}; its log says why)')
        if self.stop_requested.is_set():
            return
        if state != 'active':
            raise BringupError(f'node {name}: lifecycle state {state or "unknown"}, not active')
        print(f'[bringup] {name}: lifecycle active', flush=True)

    def _deactivate(self, name: str) -> None:
        """Deactivate the lifecycle node ``name`` if it is active (its drives ramp and disable)."""
        from lifecycle_msgs.msg import Transition

        probe, process = self.probe, self.processes[name]
        if probe is None or process.poll() is not None:
            return
        if self.lifecycle_state(probe, name, process, 5.0) != 'active':
            return
        ok = self.change_state(probe, name, process, Transition.TRANSITION_DEACTIVATE, 10.0)
        print(f'[bringup] {name}: lifecycle deactivate '
              + {True: 'done', False: 'refused', None: 'not answered'}[ok], flush=True)

    def _wait_ready(self, probe, name: str, process: subprocess.Popen, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self.stop_requested.is_set():
            if process.poll() is not None:
                raise BringupError(f'node {name} exited with status {process.returncode} '
                                   'while starting')
            probe.spin_once(0.05)
            if probe.statuses_of(name):
                print(f'[bringup] {name} is up', flush=True)
                return
        if self.stop_requested.is_set():
            return
        raise BringupError(f'node {name} published no /diagnostics within {timeout_s} s')

    def exited(self) -> list[tuple[str, int]]:
        """Nodes that have exited, with their exit status."""
        return [(name, p.returncode) for name, p in self.processes.items()
                if p.poll() is not None]

    def stop(self) -> dict[str, int]:
        """Stop the nodes in two waves (see the module docstring); return their exit statuses.

        Idempotent: a node is signalled at most once, and one that already exited is only
        reaped. A node still running ``stop_timeout_s`` after its signal is killed.
        """
        first = [e.name for e in self.nodes if not e.stop_last and e.name in self.processes]
        last = [e.name for e in self.nodes if e.stop_last and e.name in self.processes]
        codes: dict[str, int] = {}
        lifecycle = {e.name for e in self.nodes if e.lifecycle}
        for wave in (first, last):
            for name in wave:
                process = self.processes[name]
                if name in lifecycle and name not in self._stopped:
                    self._deactivate(name)
                signalled = any(self.processes[n] is process for n in self._stopped)
                if process.poll() is None and not signalled:
                    process.send_signal(signal.SIGINT)      # once per process (container)
                self._stopped.add(name)
            deadline = time.monotonic() + self.stop_timeout_s
            for name in wave:
                codes[name] = self._reap(name, deadline)
        if self._params_dir is not None:
            shutil.rmtree(self._params_dir, ignore_errors=True)
            self._params_dir = None
        return codes

    def _reap(self, name: str, deadline: float) -> int:
        process = self.processes[name]
        try:
            return process.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            self.killed.append(name)
            print(f'[bringup] {name} did not stop within {self.stop_timeout_s} s: killed',
                  file=sys.stderr, flush=True)
            return process.wait()


class DiagnosticsWatch:
    """A probe node that keeps the newest /diagnostics status of every status name.

    In ``namespace`` (the stack's): its relative names resolve there, and it keeps only the
    statuses of that namespace's nodes (prefixed ``robot_a/``: ctr_common.diagnostics), under
    their names without the prefix; in the root namespace, only unprefixed ones.
    """

    def __init__(self, name: str = 'bringup_probe', namespace: str = ''):
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy

        from ctr_common.diagnostics import namespace_prefix
        from ctr_common.node_runner import make_executor

        self.node = rclpy.create_node(name, namespace=namespace or '/')
        self.prefix = namespace_prefix(self.node.get_namespace())
        self.latest: dict[str, object] = {}
        # the last statuses of each name with their time.monotonic() of arrival
        self.history: dict[str, collections.deque] = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_array, 50)
        # one executor for the probe's life (rclpy.spin_once(node) adds and removes the node
        # on the global executor at every call: a third of a core at the bench's rates)
        self.executor = make_executor()
        self.executor.add_node(self.node)

    def _on_array(self, msg) -> None:
        from ctr_common.diagnostics import own_statuses

        now = time.monotonic()
        for status in own_statuses(msg.status, self.prefix):
            self.latest[status.name] = status
            self.history.setdefault(status.name, collections.deque(maxlen=30)).append(
                (now, status))

    def spin_once(self, timeout_s: float) -> None:
        """Process pending callbacks, waiting at most ``timeout_s``."""
        self.executor.spin_once(timeout_sec=timeout_s)

    def call_idempotent(self, client, make_request, timeout_s: float, retry_s: float = 2.0,
                        check=None, on_retry=None):
        """Call a service whose request may be repeated; return the response or None.

        A request unanswered after ``retry_s`` is sent again, until ``timeout_s``: a client is
        "ready" once it has matched the server's request reader, and a response sent before
        the server has matched the client's response reader is lost (on a slow host, the
        first call after start-up: a CI run's "adaptive_estimator/enable did not answer
        within 10.0 s" while the stack ran on). Only for services that a repeated request
        does not harm (enable, reset, restart, tare, a shape solve), never for lifecycle
        transitions. ``check()`` runs between spins (it may raise); ``on_retry()`` is told.
        Spins once at a time, not with the executor's ``spin_until_future_complete``: on
        rclpy's EventsExecutor (the probe's) that kept a core busy while it waited and, with
        the service in this process, never returned (10 min at 100 % of a core, session 12).
        """
        now = time.monotonic()
        deadline = now + timeout_s
        futures, asked = [client.call_async(make_request())], now
        answered = None
        while answered is None:
            if check is not None:
                check()
            now = time.monotonic()
            if now >= deadline:
                break
            if now - asked > retry_s:      # the earlier requests stay open: a slow answer
                if on_retry is not None:   # to any of them is as good
                    on_retry()
                futures.append(client.call_async(make_request()))
                asked = now
            self.spin_once(min(0.01, max(deadline - now, 0.0)))
            answered = next((f for f in futures if f.done()), None)
        for future in futures:
            if not future.done():
                client.remove_pending_request(future)
        return None if answered is None else answered.result()

    def statuses_of(self, node_name: str) -> list:
        """Statuses named ``node_name`` or ``node_name: ...`` (the stack's convention)."""
        return [s for n, s in self.latest.items()
                if n == node_name or n.startswith(f'{node_name}:')]

    def destroy(self) -> None:
        """Destroy the probe node."""
        self.executor.remove_node(self.node)
        self.node.destroy_node()


def _import_type(type_name: str):
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _check_topics_and_services(probe, checks, supervisor, deadline) -> bool:
    from rclpy.qos import qos_profile_sensor_data

    node = probe.node
    received: dict[str, list] = {c.name: [] for c in checks if c.kind == 'topic'}
    subscriptions = {}
    for c in checks:
        if c.kind == 'topic':
            subscriptions[c.name] = node.create_subscription(
                _import_type(c.type_name), c.name,
                lambda msg, n=c.name: received[n].append(msg), qos_profile_sensor_data)
    ok = True
    for c in checks:
        if c.kind == 'topic':
            while len(received[c.name]) < c.count and time.monotonic() < deadline \
                    and not supervisor.should_stop():
                probe.spin_once(0.05)
            # checked: unsubscribe (a 1 kHz stream taken by the probe costs the stack CPU,
            # and a publisher with no subscriber left may stop building its messages)
            node.destroy_subscription(subscriptions.pop(c.name))
            got = len(received[c.name])
            passed = got >= c.count
            sample = str(received[c.name][-1])[:160] + '...' if got else ''
            print(f'[smoke] topic {node.resolve_topic_name(c.name)} ({c.type_name}): {got} '
                  'messages '
                  f'{"OK" if passed else "MISSING"}' + (f'; last: {sample}' if got else ''),
                  flush=True)
        elif c.kind == 'service':
            srv_type = _import_type(c.type_name)
            client = node.create_client(srv_type, c.name)
            passed = client.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic()))
            response = None
            if passed:
                response = probe.call_idempotent(
                    client, lambda t=srv_type, r=c.request: t.Request(**(r or {})),
                    max(0.1, deadline - time.monotonic()),
                    on_retry=lambda n=c.name: print(f'[smoke] service {n}: no answer within 2 '
                                                    's, asking again', flush=True))
                passed = response is not None
            text = str(response)[:200] if response is not None else ''
            print(f'[smoke] service {node.resolve_service_name(c.name)} ({c.type_name}): '
                  f'{"answered" if passed else "NO ANSWER"}' + (f': {text}' if text else ''),
                  flush=True)
        else:
            continue
        ok = ok and passed
    return ok


def _check_tracking(probe, spec: dict, supervisor, deadline) -> bool:
    """Wait until the robot's true tip stays within ``within_m`` of the goal for ``hold_s``."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import qos_profile_sensor_data

    newest: dict[str, tuple] = {}

    def keep(key):
        def store(msg):
            p = msg.pose.position
            newest[key] = (p.x, p.y, p.z)
        return store

    subscriptions = (
        probe.node.create_subscription(PoseStamped, spec['actual'], keep('actual'), 10),
        probe.node.create_subscription(PoseStamped, spec['goal'], keep('goal'),
                                       qos_profile_sensor_data))
    try:
        return _wait_for_tracking(probe, spec, newest, supervisor, deadline)
    finally:
        for subscription in subscriptions:
            probe.node.destroy_subscription(subscription)


def _wait_for_tracking(probe, spec: dict, newest: dict, supervisor, deadline) -> bool:
    within, hold = float(spec['within_m']), float(spec['hold_s'])
    spec = dict(spec, actual=probe.node.resolve_topic_name(spec['actual']),
                goal=probe.node.resolve_topic_name(spec['goal']))
    since = None
    best = float('inf')
    while time.monotonic() < deadline and not supervisor.should_stop():
        probe.spin_once(0.02)
        if len(newest) < 2:
            continue
        error = sum((a - g) ** 2 for a, g in zip(newest['actual'], newest['goal'])) ** 0.5
        best = min(best, error)
        if error <= within:
            since = since or time.monotonic()
            if time.monotonic() - since >= hold:
                print(f'[smoke] tracking {spec["actual"]} -> {spec["goal"]}: within '
                      f'{within * 1e3:.1f} mm for {hold:.1f} s (now {error * 1e3:.2f} mm) OK',
                      flush=True)
                return True
        else:
            since = None
    print(f'[smoke] tracking {spec["actual"]} -> {spec["goal"]}: NOT within {within * 1e3:.1f} '
          f'mm for {hold:.1f} s (best {best * 1e3:.2f} mm)', flush=True)
    return False


def _check_diagnostics(probe, node_names: Sequence[str], skip: Sequence[str] = ()) -> bool:
    """No status of the named nodes may be ERROR or STALE now (WARN is reported, allowed).

    Statuses named in ``skip`` (the loop-rate statuses of a RateCheck) are judged there.
    """
    ok = True
    for _ in range(25):          # half a second to collect fresh statuses
        probe.spin_once(0.02)
    for name in node_names:
        statuses = [s for s in probe.statuses_of(name) if s.name not in skip]
        if not statuses:
            print(f'[smoke] diagnostics of {name}: NONE', flush=True)
            ok = False
        for status in statuses:
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            passed = level <= 1
            ok = ok and passed
            word = {0: 'OK', 1: 'WARN (allowed)'}.get(level, 'ERROR')
            print(f'[smoke] diagnostics {status.name}: {word} ({status.message})', flush=True)
    return ok


def window_rates(history, after: float, count: int) -> tuple[list[float], float] | None:
    """Return the first ``count`` window rates received after ``after``, and the configured one.

    ``history`` holds (arrival time, status) pairs; each status carries
    ``rate_in_window_hz`` over its 1 s window and ``rate_configured_hz``. None until
    ``count`` such statuses have come, or when a status lacks a rate.
    """
    rates, configured = [], None
    for arrived, status in history:
        if arrived < after:
            continue
        values = {kv.key: kv.value for kv in status.values}
        try:
            rates.append(float(values['rate_in_window_hz']))
            configured = float(values['rate_configured_hz'])
        except (KeyError, ValueError):
            return None
        if len(rates) == count:
            return rates, configured
    return None


def _check_rates(probe, spec: RateCheck, since: float, deadline: float) -> bool:
    """Each listed loop's rate over ``spec.windows`` diagnostics windows against its own.

    The windows judged began after ``since`` (time.monotonic(): when the smoke's own
    subscriptions to the stack's fast topics ended; statuses come every second and cover
    the second before): the probe taking a 1 kHz stream is the observer's load, not the
    stack's, which the bench leaves out the same way. Consecutive windows are averaged (a
    rate over ``windows`` seconds: one second of a shared machine is a coin toss at 95 %),
    and the slowest window is printed beside. Waits for them until ``deadline``.
    """
    after = since + RATE_WINDOW_S
    def judged(name):
        return window_rates(probe.history.get(name, ()), after, spec.windows)
    while time.monotonic() < deadline and any(judged(n) is None for n in spec.statuses):
        probe.spin_once(0.05)
    ok = True
    for name in spec.statuses:
        found = judged(name)
        if found is None:
            print(f'[smoke] rate {name}: NO RATE REPORTED in {spec.windows} windows', flush=True)
            ok = ok and not spec.enforced(name)
            continue
        rates, configured = found
        achieved = sum(rates) / len(rates)
        kept = achieved >= spec.min_fraction * configured
        ok = ok and (kept or not spec.enforced(name))
        word = 'OK' if kept else ('NOT KEPT' if spec.enforced(name) else
                                  'NOT KEPT (not enforced)')
        print(f'[smoke] rate {name}: {achieved:.1f} of {configured:.0f} Hz over '
              f'{len(rates)} s, slowest second {min(rates):.1f} Hz '
              f'(needs {100 * spec.min_fraction:.0f} %) {word}'
              + ('' if kept else f" (each second: {', '.join(f'{r:.1f}' for r in rates)})"),
              flush=True)
    return ok


def run_smoke(checks: Sequence[Expectation], tracking: dict | None,
              diagnostics_ok: Sequence[str], supervisor: Supervisor, probe,
              timeout_s: float, rates: RateCheck | None = None) -> bool:
    """Check every expectation against the running nodes; print what was exchanged."""
    deadline = time.monotonic() + timeout_s
    ok = _check_topics_and_services(probe, checks, supervisor, deadline)
    if tracking:
        ok = _check_tracking(probe, tracking, supervisor, deadline) and ok
    probe_done = time.monotonic()        # the probe takes no stack topic from here on
    if diagnostics_ok:
        ok = _check_diagnostics(probe, diagnostics_ok, rates.statuses if rates else ()) and ok
    if rates:
        ok = _check_rates(probe, rates, probe_done, time.monotonic() + RATE_WAIT_S) and ok
    return ok


def _supervise(supervisor: Supervisor, probe) -> bool:
    """Run until a stop request; False if a node exited. Reports status changes.

    A status is printed when first seen and whenever its level, or the lifecycle state it
    reports (``lifecycle_state``), changes.
    """
    levels: dict[str, tuple] = {}
    while not supervisor.stop_requested.is_set():
        dead = supervisor.exited()
        if dead:
            name, code = dead[0]
            print(f'[bringup] {name} exited by itself with {describe_exit(code)}: stopping '
                  'the stack', file=sys.stderr, flush=True)
            return False
        probe.spin_once(0.1)
        for name, status in probe.latest.items():
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            # a lifecycle node's change of state is reported too (its level may stay OK)
            lifecycle = next((kv.value for kv in status.values if kv.key == 'lifecycle_state'),
                             None)
            if levels.get(name) != (level, lifecycle):       # first seen, or changed
                word = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}.get(level, str(level))
                print(f'[bringup] {name}: {word}: {status.message}', flush=True)
            levels[name] = (level, lifecycle)
    return True


def probe_at_the_stack_nice(nodes) -> None:
    """Give this process (probe, supervisor) the stack's most favourable ``process_nice``.

    After the nodes have started (they keep their own): an observer below the stack is the
    first to starve on a slow host (:func:`ctr_control.stack_bench.stack_process_nice`).
    """
    from ctr_common.realtime import apply_process_nice
    from ctr_control.stack_bench import stack_process_nice

    nice = stack_process_nice(nodes)
    problems = apply_process_nice(nice)
    for problem in problems:
        print(f'[bringup] probe: {problem}', flush=True)
    if nice and not problems:
        print(f'[bringup] probe at nice {nice}, as the stack (process_nice)', flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ctr-bringup``."""
    parser = argparse.ArgumentParser(prog='ctr-bringup', description=__doc__.split('\n')[0])
    parser.add_argument('--config', type=Path, default=DEFAULT_CONFIG,
                        help='bring-up file (default: config/bringup.yaml)')
    parser.add_argument('--namespace', metavar='NS',
                        help="put every node under this namespace (e.g. /robot_a; overrides "
                             "the bring-up file's namespace): a second robot's stack")
    parser.add_argument('--smoke', action='store_true',
                        help='check the listed topics, services, tracking and diagnostics, '
                             'then stop')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='smoke: seconds allowed for all checks (default 60)')
    parser.add_argument('--bench', type=float, metavar='SECONDS',
                        help='stack benchmark: measure the running stack for SECONDS (CPU, '
                             'memory, loop rates, topic rates, tracking), print a table, stop')
    parser.add_argument('--settle', type=float, default=20.0,
                        help='bench: seconds to let the stack settle before measuring; longer '
                             "than the loops' period windows (4096 periods: 16 s at 250 Hz), "
                             'so that no start-up stall counts (default 20)')
    parser.add_argument('--all-topics', action='store_true',
                        help='bench: count the 1 kHz topics and the on-demand wrench too '
                             '(costs the probe CPU, and the stack the wrench stream)')
    parser.add_argument('--json', type=Path, metavar='FILE',
                        help='bench: also write the report to FILE as JSON')
    parser.add_argument('--trace', type=Path, metavar='FILE.npz',
                        help='bench: also record the control chain (goal, set points, joints, '
                             'tips, models, statuses) to FILE.npz; read it with python -m '
                             'ctr_control.stack_trace FILE.npz (costs the probe CPU)')
    parser.add_argument('--stop-timeout', type=float, default=15.0,
                        help='seconds a node may take to stop before it is killed (default 15)')
    args = parser.parse_args(argv)
    # First of all: Ctrl-C, SIGTERM or SIGHUP only request a stop (the nodes are then stopped
    # in order); a repeated one changes nothing.
    stop_requested = threading.Event()
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda *_: stop_requested.set())
    try:
        nodes, checks, tracking, diagnostics_ok, rates = load_bringup(args.config)
        environment = load_environment(args.config)
        if args.namespace is not None:
            nodes = with_namespace(nodes, args.namespace)
    except BringupError as exc:
        print(f'ctr-bringup: error: {exc}', file=sys.stderr)
        return 2
    for line in apply_environment(environment):   # before rclpy: the probe's DDS too
        print(f'[bringup] environment: {line}', flush=True)
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    namespace = nodes[0].namespace if nodes else ''
    if namespace:
        print(f'[bringup] namespace {namespace}', flush=True)
    probe = DiagnosticsWatch(namespace=namespace)
    supervisor = Supervisor(nodes, stop_requested, args.stop_timeout)
    ok = True
    try:
        supervisor.start(probe)
        probe_at_the_stack_nice(nodes)
        if args.smoke:
            ok = run_smoke(checks, tracking, diagnostics_ok, supervisor, probe, args.timeout,
                           rates)
            ok = ok and not stop_requested.is_set()
        elif args.bench is not None:
            from ctr_control.stack_bench import run_bench, write_report
            report = run_bench(supervisor, probe, args.bench, args.settle, nodes,
                               args.all_topics, args.trace)
            write_report(report, args.json)
            ok = not report['exited_nodes'] and not stop_requested.is_set()
        else:
            ok = _supervise(supervisor, probe)
    except BringupError as exc:
        print(f'ctr-bringup: error: {exc}', file=sys.stderr)
        ok = False
    except Exception:           # a bug of ours: still stop the nodes in order, then explain
        failure = traceback.format_exc()
        print(f'ctr-bringup: internal error, stopping the nodes:\n{failure}', file=sys.stderr,
              flush=True)
        ok = False
    if stop_requested.is_set():
        print('[bringup] stop requested: stopping the nodes', flush=True)
    crashed = supervisor.exited()
    codes = supervisor.stop()
    probe.destroy()
    rclpy.try_shutdown()
    for name, code in codes.items():
        print(f'[bringup] {name} exited with {describe_exit(code)}', flush=True)
    clean = not crashed and all(code == 0 for code in codes.values())
    if args.smoke:
        print(f'[smoke] {"PASSED" if ok and clean else "FAILED"}', flush=True)
    # Finalisation would put SIG_DFL back (a late Ctrl-C would then kill us with -2).
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    return 0 if ok and clean else 1


if __name__ == '__main__':
    sys.exit(main())

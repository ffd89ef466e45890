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
before the next starts.

On a full ROS 2 install the same nodes start with ``ros2 run <pkg> <exe>``.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
import importlib
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import yaml

# env.sh exports CTR_CONFIG_DIR (the repository's config/); the fallback is the
# source tree, which a --symlink-install build resolves to.
CONFIG_DIR = Path(os.environ.get('CTR_CONFIG_DIR',
                                 Path(__file__).resolve().parents[3] / 'config'))
DEFAULT_CONFIG = CONFIG_DIR / 'bringup.yaml'


class BringupError(RuntimeError):
    """The bring-up file is invalid or a node could not be started."""


@dataclass(frozen=True)
class NodeEntry:
    """One node to start: its name, executable and parameter file."""

    name: str
    executable: str
    params_file: Path | None


@dataclass(frozen=True)
class Expectation:
    """A smoke check: a topic that must deliver messages, or a service that must answer."""

    kind: str          # 'topic' or 'service'
    name: str
    type_name: str     # e.g. 'geometry_msgs/msg/PoseStamped'
    count: int = 1
    request: dict | None = None


def load_bringup(path: Path) -> tuple[list[NodeEntry], list[Expectation], dict | None,
                                      list[str]]:
    """Parse a bring-up file; raise BringupError naming the offending field."""
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except FileNotFoundError:
        raise BringupError(f'bring-up file {path} does not exist') from None
    except yaml.YAMLError as exc:
        raise BringupError(f'{path}: invalid YAML: {exc}') from None
    if not isinstance(data, dict) or not isinstance(data.get('nodes'), list):
        raise BringupError(f"{path}: expected a mapping with a 'nodes' list")
    nodes = []
    for i, entry in enumerate(data['nodes']):
        where = f'{path}: nodes[{i}]'
        if not isinstance(entry, dict) or not {'name', 'executable'} <= entry.keys():
            raise BringupError(f"{where}: needs 'name' and 'executable'")
        params = entry.get('params_file')
        params_path = (path.parent / params) if params else None
        if params_path is not None and not params_path.is_file():
            raise BringupError(f'{where}.params_file: {params_path} does not exist')
        nodes.append(NodeEntry(str(entry['name']), str(entry['executable']), params_path))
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
    return nodes, checks, tracking, diagnostics_ok


def _die_with_parent() -> None:
    """In the child: get SIGINT (a clean stop) if the supervisor dies (Linux prctl)."""
    try:
        import ctypes
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(1, signal.SIGINT)   # PR_SET_PDEATHSIG
    except OSError:
        pass


def _command(entry: NodeEntry) -> list[str]:
    exe = shutil.which(entry.executable)
    if exe is None:
        raise BringupError(f'node {entry.name}: executable {entry.executable!r} is not on PATH '
                           '(source env.sh, or run tools/bootstrap.sh)')
    cmd = [exe, '--ros-args', '-r', f'__node:={entry.name}']
    if entry.params_file is not None:
        cmd += ['--params-file', str(entry.params_file)]
    return cmd


class Supervisor:
    """Start, watch and stop the node processes."""

    def __init__(self, nodes: Sequence[NodeEntry]):
        self.nodes = list(nodes)
        self.processes: dict[str, subprocess.Popen] = {}

    def start(self, probe=None, ready_timeout_s: float = 60.0) -> None:
        """Start the nodes in file order; raise BringupError if one cannot be started.

        With a ``probe`` (a :class:`DiagnosticsWatch`), each node must publish its first
        /diagnostics (which it does once constructed and spinning) before the next one
        starts: heavy start-ups (numba kernels, model files) then do not starve the
        deadline loops of nodes already running, and a node that dies while starting is
        named at once.
        """
        for entry in self.nodes:
            process = subprocess.Popen(_command(entry), env=os.environ.copy(),
                                       preexec_fn=_die_with_parent)
            self.processes[entry.name] = process
            print(f'[bringup] started {entry.name} (pid {process.pid})', flush=True)
            if probe is not None:
                self._wait_ready(probe, entry.name, process, ready_timeout_s)

    @staticmethod
    def _wait_ready(probe, name: str, process: subprocess.Popen, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if process.poll() is not None:
                raise BringupError(f'node {name} exited with status {process.returncode} '
                                   'while starting')
            probe.spin_once(0.05)
            if probe.statuses_of(name):
                print(f'[bringup] {name} is up', flush=True)
                return
        raise BringupError(f'node {name} published no /diagnostics within {timeout_s} s')

    def exited(self) -> list[tuple[str, int]]:
        """Nodes that have exited, with their exit status."""
        return [(name, p.returncode) for name, p in self.processes.items()
                if p.poll() is not None]

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """SIGINT every running node, escalate to SIGKILL after ``timeout_s``."""
        for p in self.processes.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        codes = {}
        for name, p in self.processes.items():
            try:
                codes[name] = p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                codes[name] = p.wait()
                print(f'[bringup] {name} did not stop within {timeout_s} s: killed', flush=True)
        return codes


class DiagnosticsWatch:
    """A probe node that keeps the newest /diagnostics status of every status name."""

    def __init__(self, name: str = 'bringup_probe'):
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy

        self.node = rclpy.create_node(name)
        self.latest: dict[str, object] = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_array, 50)

    def _on_array(self, msg) -> None:
        for status in msg.status:
            self.latest[status.name] = status

    def spin_once(self, timeout_s: float) -> None:
        """Process pending callbacks, waiting at most ``timeout_s``."""
        import rclpy
        rclpy.spin_once(self.node, timeout_sec=timeout_s)

    def statuses_of(self, node_name: str) -> list:
        """Statuses named ``node_name`` or ``node_name: ...`` (the stack's convention)."""
        return [s for n, s in self.latest.items()
                if n == node_name or n.startswith(f'{node_name}:')]

    def destroy(self) -> None:
        """Destroy the probe node."""
        self.node.destroy_node()


def _import_type(type_name: str):
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _check_topics_and_services(probe, checks, supervisor, deadline) -> bool:
    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    node = probe.node
    received: dict[str, list] = {c.name: [] for c in checks if c.kind == 'topic'}
    for c in checks:
        if c.kind == 'topic':
            node.create_subscription(_import_type(c.type_name), c.name,
                                     lambda msg, n=c.name: received[n].append(msg),
                                     qos_profile_sensor_data)
    ok = True
    for c in checks:
        if c.kind == 'topic':
            while len(received[c.name]) < c.count and time.monotonic() < deadline \
                    and not supervisor.exited():
                probe.spin_once(0.05)
            got = len(received[c.name])
            passed = got >= c.count
            sample = str(received[c.name][-1])[:160] + '...' if got else ''
            print(f'[smoke] topic {c.name} ({c.type_name}): {got} messages '
                  f'{"OK" if passed else "MISSING"}' + (f'; last: {sample}' if got else ''),
                  flush=True)
        elif c.kind == 'service':
            srv_type = _import_type(c.type_name)
            client = node.create_client(srv_type, c.name)
            passed = client.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic()))
            response = None
            if passed:
                future = client.call_async(srv_type.Request(**(c.request or {})))
                rclpy.spin_until_future_complete(
                    node, future, timeout_sec=max(0.1, deadline - time.monotonic()))
                response = future.result()
                passed = response is not None
            text = str(response)[:200] if response is not None else ''
            print(f'[smoke] service {c.name} ({c.type_name}): '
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

    probe.node.create_subscription(PoseStamped, spec['actual'], keep('actual'), 10)
    probe.node.create_subscription(PoseStamped, spec['goal'], keep('goal'),
                                   qos_profile_sensor_data)
    within, hold = float(spec['within_m']), float(spec['hold_s'])
    since = None
    best = float('inf')
    while time.monotonic() < deadline and not supervisor.exited():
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


def _check_diagnostics(probe, node_names: Sequence[str]) -> bool:
    """No status of the named nodes may be ERROR or STALE now (WARN is reported, allowed)."""
    ok = True
    for _ in range(25):          # half a second to collect fresh statuses
        probe.spin_once(0.02)
    for name in node_names:
        statuses = probe.statuses_of(name)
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


def run_smoke(checks: Sequence[Expectation], tracking: dict | None,
              diagnostics_ok: Sequence[str], supervisor: Supervisor, probe,
              timeout_s: float) -> bool:
    """Check every expectation against the running nodes; print what was exchanged."""
    deadline = time.monotonic() + timeout_s
    ok = _check_topics_and_services(probe, checks, supervisor, deadline)
    if tracking:
        ok = _check_tracking(probe, tracking, supervisor, deadline) and ok
    if diagnostics_ok:
        ok = _check_diagnostics(probe, diagnostics_ok) and ok
    return ok


def _supervise(supervisor: Supervisor, probe, stop_requested: list) -> bool:
    """Run until a stop request; False if a node exited. Reports status changes."""
    levels: dict[str, int] = {}
    while not stop_requested:
        dead = supervisor.exited()
        if dead:
            name, code = dead[0]
            print(f'[bringup] {name} exited with status {code}: stopping the stack',
                  file=sys.stderr, flush=True)
            return False
        probe.spin_once(0.1)
        for name, status in probe.latest.items():
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            if levels.get(name, 0) != level:
                word = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}.get(level, str(level))
                print(f'[bringup] {name}: {word}: {status.message}', flush=True)
            levels[name] = level
    return True


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ctr-bringup``."""
    parser = argparse.ArgumentParser(prog='ctr-bringup', description=__doc__.split('\n')[0])
    parser.add_argument('--config', type=Path, default=DEFAULT_CONFIG,
                        help='bring-up file (default: config/bringup.yaml)')
    parser.add_argument('--smoke', action='store_true',
                        help='check the listed topics, services, tracking and diagnostics, '
                             'then stop')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='smoke: seconds allowed for all checks (default 60)')
    args = parser.parse_args(argv)
    try:
        nodes, checks, tracking, diagnostics_ok = load_bringup(args.config)
    except BringupError as exc:
        print(f'ctr-bringup: error: {exc}', file=sys.stderr)
        return 2
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    # Our own handlers: Ctrl-C or SIGTERM stops the children in order, then us.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    probe = DiagnosticsWatch()
    supervisor = Supervisor(nodes)
    stop_requested: list = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop_requested.append(True))
    ok = True
    try:
        supervisor.start(probe)
        if args.smoke:
            ok = run_smoke(checks, tracking, diagnostics_ok, supervisor, probe, args.timeout)
        else:
            ok = _supervise(supervisor, probe, stop_requested)
    except BringupError as exc:
        print(f'ctr-bringup: error: {exc}', file=sys.stderr)
        ok = False
    except KeyboardInterrupt:
        pass
    crashed = supervisor.exited()
    codes = supervisor.stop()
    probe.destroy()
    rclpy.try_shutdown()
    for name, code in codes.items():
        print(f'[bringup] {name} exited with status {code}', flush=True)
    if args.smoke:
        clean = not crashed and all(code == 0 for code in codes.values())
        print(f'[smoke] {"PASSED" if ok and clean else "FAILED"}', flush=True)
        return 0 if ok and clean else 1
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())

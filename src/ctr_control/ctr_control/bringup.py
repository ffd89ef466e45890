"""Bring up the stack without ros2 launch: ``ctr-bringup [--smoke] [--config FILE]``.

There is no ``launch`` on PyPI, so this small supervisor starts the nodes listed
in a bring-up file (``config/bringup.yaml``) as child processes, each with
``--ros-args --params-file``, and watches them:

- normal run: until SIGINT/SIGTERM; if any node exits, every other node is
  stopped (a control stack missing one of its nodes must not keep moving) and
  the supervisor exits non-zero naming the node;
- ``--smoke``: waits until each listed topic has delivered messages and each
  listed service has answered a call, prints that exchange, stops the nodes with
  SIGINT and checks that each exited cleanly. Exit 0 only if all of it held.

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


def load_bringup(path: Path) -> tuple[list[NodeEntry], list[Expectation]]:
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
    return nodes, checks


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

    def start(self) -> None:
        """Start every node; raise BringupError if one cannot be started."""
        for entry in self.nodes:
            self.processes[entry.name] = subprocess.Popen(_command(entry), env=os.environ.copy())
            print(f'[bringup] started {entry.name} (pid {self.processes[entry.name].pid})',
                  flush=True)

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


def _import_type(type_name: str):
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def run_smoke(checks: Sequence[Expectation], supervisor: Supervisor,
              timeout_s: float) -> bool:
    """Check every expectation against the running nodes; print what was exchanged."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    rclpy.init()
    probe = rclpy.create_node('bringup_smoke_probe')
    received: dict[str, list] = {c.name: [] for c in checks if c.kind == 'topic'}
    for c in checks:
        if c.kind == 'topic':
            probe.create_subscription(_import_type(c.type_name), c.name,
                                      lambda msg, n=c.name: received[n].append(msg),
                                      qos_profile_sensor_data)
    ok = True
    deadline = time.monotonic() + timeout_s
    try:
        for c in checks:
            if c.kind == 'topic':
                while len(received[c.name]) < c.count and time.monotonic() < deadline:
                    rclpy.spin_once(probe, timeout_sec=0.05)
                    if supervisor.exited():
                        break
                got = len(received[c.name])
                passed = got >= c.count
                sample = received[c.name][-1] if got else None
                print(f'[smoke] topic {c.name} ({c.type_name}): {got} messages '
                      f'{"OK" if passed else "MISSING"}' + (f'; last: {sample}' if sample else ''),
                      flush=True)
            else:
                srv_type = _import_type(c.type_name)
                client = probe.create_client(srv_type, c.name)
                passed = client.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic()))
                response = None
                if passed:
                    request = srv_type.Request(**(c.request or {}))
                    future = client.call_async(request)
                    rclpy.spin_until_future_complete(
                        probe, future, timeout_sec=max(0.1, deadline - time.monotonic()))
                    response = future.result()
                    passed = response is not None
                print(f'[smoke] service {c.name} ({c.type_name}): '
                      f'{"answered" if passed else "NO ANSWER"}'
                      + (f': {response}' if response is not None else ''), flush=True)
            ok = ok and passed
    finally:
        probe.destroy_node()
        rclpy.shutdown()
    return ok


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ctr-bringup``."""
    parser = argparse.ArgumentParser(prog='ctr-bringup', description=__doc__.split('\n')[0])
    parser.add_argument('--config', type=Path, default=DEFAULT_CONFIG,
                        help='bring-up file (default: config/bringup.yaml)')
    parser.add_argument('--smoke', action='store_true',
                        help='check the listed topics and services, then stop')
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='smoke: seconds allowed for all checks (default 30)')
    args = parser.parse_args(argv)
    try:
        nodes, checks = load_bringup(args.config)
        supervisor = Supervisor(nodes)
        supervisor.start()
    except BringupError as exc:
        print(f'ctr-bringup: error: {exc}', file=sys.stderr)
        return 2
    stop_requested = []
    signal.signal(signal.SIGTERM, lambda *_: stop_requested.append(True))
    try:
        if args.smoke:
            ok = run_smoke(checks, supervisor, args.timeout)
        else:
            ok = True
            while not stop_requested:
                dead = supervisor.exited()
                if dead:
                    name, code = dead[0]
                    print(f'[bringup] {name} exited with status {code}: stopping the stack',
                          file=sys.stderr, flush=True)
                    ok = False
                    break
                time.sleep(0.1)
    except KeyboardInterrupt:
        ok = True
    crashed = supervisor.exited()
    codes = supervisor.stop()
    for name, code in codes.items():
        print(f'[bringup] {name} exited with status {code}', flush=True)
    if args.smoke:
        clean = not crashed and all(code == 0 for code in codes.values())
        print(f'[smoke] {"PASSED" if ok and clean else "FAILED"}', flush=True)
        return 0 if ok and clean else 1
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())

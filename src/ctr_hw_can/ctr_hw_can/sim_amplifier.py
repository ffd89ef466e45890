"""Simulated CiA 402 amplifiers that speak the driver's protocol on a python-can bus.

:class:`SimulatedAmplifier` is one drive: NMT slave with heartbeat producer, expedited SDO
server for a few objects, the CiA 402 state machine, one synchronous RPDO1 (applied at SYNC)
and one synchronous TPDO1 (position sampled and sent at SYNC). Its motor integrates the
commanded velocity with a first-order lag and the drive's own acceleration limit:

    dv/dt = sat_a((v_target - v) / tau),   dx/dt = v          (counts, counts/s)

with quick-stop and fault reactions ramping to zero at the quick-stop deceleration.

:class:`SimulatedAmplifierBank` puts several amplifiers on one bus connection (one receive
queue: the virtual bus copies every frame into every connection's queue, so one connection
per bank instead of per drive keeps the in-process simulation cheap) and either is polled
(tests, simulated time) or runs its own thread (the node).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import threading
import time

import can

from ctr_hw_can import cia402 as co
from ctr_hw_can import codec
from ctr_hw_can.config import AmplifierDynamics, JointConfig

DEVICE_TYPE_CIA402_SERVO = 0x00020192
SUBSTEP_S = 0.00025
EMCY_SYNC_LOSS = 0x8250          # CiA 301: RPDO timeout (used for SYNC/RPDO loss)

_READ_ONLY = {co.OD_DEVICE_TYPE, co.OD_STATUSWORD, co.OD_POSITION_ACTUAL,
              co.OD_VELOCITY_ACTUAL, co.OD_MODES_OF_OPERATION_DISPLAY, co.OD_CURRENT_ACTUAL}
_DOWNLOAD_SIZES = {v: k for k, v in co.SDO_DOWNLOAD_REQUEST.items()}
_UPLOAD_COMMAND = {n: cmd for cmd, n in co.SDO_UPLOAD_RESPONSE.items()}


@dataclass
class InjectedFaults:
    """Faults a test can switch on in one amplifier."""

    drop_heartbeat: bool = False     # keep working, send no heartbeat
    silent: bool = False             # stop answering: ignore every frame, send nothing
    persistent_fault: bool = False   # fault reset is refused until clear_fault()


class SimulatedAmplifier:
    """One simulated drive (see the module docstring); positions in counts."""

    def __init__(self, node_id: int, counts_per_unit: float, dynamics: AmplifierDynamics,
                 position_offset: float = 0.0, sync_timeout_s: float = 0.1):
        dynamics.validate(f'sim[node {node_id}]')
        self.node_id = node_id
        self.counts_per_unit = counts_per_unit
        self.position_offset = position_offset
        self.tau = dynamics.time_constant_s
        self.acceleration_limit = dynamics.acceleration_limit * counts_per_unit
        self.quick_stop_deceleration = dynamics.quick_stop_deceleration * counts_per_unit
        self.sync_timeout_s = sync_timeout_s
        self.position = (dynamics.initial_position - position_offset) * counts_per_unit
        self.velocity = 0.0
        self.acceleration = 0.0
        self.nmt = co.NmtState.PRE_OPERATIONAL
        self.state = co.DriveState.SWITCH_ON_DISABLED
        self.mode = 0
        self.target_velocity = 0
        self.controlword = 0
        self._pending_rpdo: tuple[int, int] | None = None
        self.heartbeat_period_s = 0.0
        self._next_heartbeat = math.inf
        self._last_time: float | None = None
        self._last_sync: float | None = None
        self.fault_code = 0
        self.faults = InjectedFaults()
        self._outbox: list[can.Message] = []
        self.syncs = 0

    # --- fault injection ------------------------------------------------------------------------

    def raise_emcy(self, error_code: int = 0x2310, persistent: bool = False) -> None:
        """Enter fault (after the fault reaction) and send EMCY ``error_code``."""
        self.faults.persistent_fault = persistent
        self._enter_fault(error_code)

    def clear_fault(self) -> None:
        """Remove the cause of a persistent fault (a fault reset then succeeds)."""
        self.faults.persistent_fault = False

    def drop_heartbeat(self, dropped: bool = True) -> None:
        """Stop (or resume) producing heartbeats."""
        self.faults.drop_heartbeat = dropped

    def stop_answering(self, silent: bool = True) -> None:
        """Ignore every frame and send nothing (or come back)."""
        self.faults.silent = silent

    # --- joint view -----------------------------------------------------------------------------

    @property
    def joint_position(self) -> float:
        """True position in joint units (not quantized to counts)."""
        return self.position / self.counts_per_unit + self.position_offset

    @property
    def joint_velocity(self) -> float:
        """True velocity in joint units per second."""
        return self.velocity / self.counts_per_unit

    # --- protocol -------------------------------------------------------------------------------

    def boot(self, now: float) -> list[can.Message]:
        """Power on / reset communication: send the boot-up message, enter pre-operational."""
        self.nmt = co.NmtState.PRE_OPERATIONAL
        self._pending_rpdo = None
        if self.heartbeat_period_s > 0:
            self._next_heartbeat = now + self.heartbeat_period_s
        return [] if self.faults.silent else [codec.encode_heartbeat(self.node_id,
                                                                     co.NmtState.BOOT_UP)]

    def handle(self, frame: codec.Frame, now: float) -> list[can.Message]:
        """Process one frame addressed to this drive; return the frames to send."""
        if self.faults.silent:
            return []
        if isinstance(frame, codec.Sync):
            return self._on_sync(now)
        if isinstance(frame, codec.Nmt):
            return self._on_nmt(frame.command, now)
        if isinstance(frame, codec.CommandPdo):
            if self.nmt is co.NmtState.OPERATIONAL:
                self._pending_rpdo = (frame.controlword, frame.target_velocity)
            return []
        if isinstance(frame, codec.SdoRequest) and self.nmt is not co.NmtState.STOPPED:
            return [self._on_sdo(frame, now)]
        return []

    def tick(self, now: float) -> list[can.Message]:
        """Produce what is due without a request: heartbeat, queued EMCY; SYNC-loss check."""
        self.advance(now)
        out, self._outbox = self._outbox, []
        if self.faults.silent:
            return []
        if (self.sync_timeout_s > 0 and self.state is co.DriveState.OPERATION_ENABLED
                and self._last_sync is not None and now - self._last_sync > self.sync_timeout_s):
            self._enter_fault(EMCY_SYNC_LOSS)
            out += self._outbox
            self._outbox = []
        if now >= self._next_heartbeat:
            self._next_heartbeat = max(self._next_heartbeat + self.heartbeat_period_s, now)
            if not self.faults.drop_heartbeat:
                out.append(codec.encode_heartbeat(self.node_id, self.nmt))
        return out

    @property
    def next_event_time(self) -> float:
        """Time of the next heartbeat (for a polling thread's timeout)."""
        return self._next_heartbeat

    def _on_sync(self, now: float) -> list[can.Message]:
        if self.nmt is not co.NmtState.OPERATIONAL:
            return []
        self.syncs += 1
        self._last_sync = now
        self.advance(now)
        if self._pending_rpdo is not None:
            controlword, target = self._pending_rpdo
            self._pending_rpdo = None
            self.state = co.apply_controlword(self.state, controlword, self.controlword,
                                              fault_cleared=not self.faults.persistent_fault)
            if self.state is not co.DriveState.FAULT:
                self.fault_code = 0
            self.controlword = controlword
            self.target_velocity = target
        reached = abs(self.velocity - self._reference_velocity()) < 0.01 * abs(
            self.target_velocity) + 1.0
        current = max(-1000, min(1000, round(1000 * self.acceleration / self.acceleration_limit)))
        return [codec.encode_feedback(self.node_id, co.statusword_for(self.state, reached),
                                      codec.saturate_int32(self.position), current)]

    def _on_nmt(self, command: int, now: float) -> list[can.Message]:
        if command == co.NmtCommand.START:
            self.nmt = co.NmtState.OPERATIONAL
        elif command in (co.NmtCommand.STOP, co.NmtCommand.ENTER_PRE_OPERATIONAL):
            self.nmt = (co.NmtState.STOPPED if command == co.NmtCommand.STOP
                        else co.NmtState.PRE_OPERATIONAL)
            if self.state is co.DriveState.OPERATION_ENABLED:
                self.state = co.DriveState.QUICK_STOP_ACTIVE   # abort connection: quick stop
        elif command in (co.NmtCommand.RESET_COMMUNICATION, co.NmtCommand.RESET_NODE):
            if self.state is co.DriveState.OPERATION_ENABLED:
                self.state = co.DriveState.QUICK_STOP_ACTIVE
            if command == co.NmtCommand.RESET_NODE:
                self.heartbeat_period_s = 0.0
                self._next_heartbeat = math.inf
                self.mode = 0
            return self.boot(now)
        return []

    def _on_sdo(self, request: codec.SdoRequest, now: float) -> can.Message:
        index, sub = request.index, request.subindex
        if request.command == co.SDO_UPLOAD_REQUEST:
            value, size = self._read_object(index, sub)
            if value is None:
                return self._abort(index, sub, co.SDO_ABORT_NO_OBJECT)
            data = (value & ((1 << (8 * size)) - 1)).to_bytes(size, 'little')
            return codec.encode_sdo_response(self.node_id, _UPLOAD_COMMAND[size], index, sub,
                                             data)
        size = _DOWNLOAD_SIZES[request.command]
        raw = int.from_bytes(request.data[:size], 'little')
        if index in _READ_ONLY and sub == 0:
            return self._abort(index, sub, co.SDO_ABORT_READ_ONLY)
        if (index, sub) == (co.OD_HEARTBEAT_PRODUCER_TIME, 0):
            self.heartbeat_period_s = raw / 1000.0
            self._next_heartbeat = now + self.heartbeat_period_s if raw else math.inf
        elif (index, sub) == (co.OD_MODES_OF_OPERATION, 0):
            mode = raw - 256 if raw > 127 else raw
            if mode != co.MODE_PROFILE_VELOCITY:
                return self._abort(index, sub, co.SDO_ABORT_VALUE_RANGE)
            self.mode = mode
        else:
            return self._abort(index, sub, co.SDO_ABORT_NO_OBJECT)
        return codec.encode_sdo_response(self.node_id, co.SDO_DOWNLOAD_RESPONSE, index, sub)

    def _read_object(self, index: int, sub: int) -> tuple[int | None, int]:
        if sub != 0:
            return None, 0
        table = {
            co.OD_DEVICE_TYPE: (DEVICE_TYPE_CIA402_SERVO, 4),
            co.OD_HEARTBEAT_PRODUCER_TIME: (round(self.heartbeat_period_s * 1000), 2),
            co.OD_STATUSWORD: (co.statusword_for(self.state), 2),
            co.OD_MODES_OF_OPERATION: (self.mode, 1),
            co.OD_MODES_OF_OPERATION_DISPLAY: (self.mode, 1),
            co.OD_POSITION_ACTUAL: (codec.saturate_int32(self.position), 4),
            co.OD_VELOCITY_ACTUAL: (codec.saturate_int32(self.velocity), 4),
        }
        return table.get(index, (None, 0))

    def _abort(self, index: int, sub: int, code: int) -> can.Message:
        return codec.encode_sdo_response(self.node_id, co.SDO_ABORT, index, sub,
                                         code.to_bytes(4, 'little'))

    def _enter_fault(self, error_code: int) -> None:
        self.state = co.DriveState.FAULT
        self.fault_code = error_code
        self._outbox.append(codec.encode_emergency(self.node_id, error_code))

    # --- motor ----------------------------------------------------------------------------------

    def _following(self) -> bool:
        """Tell whether the drive follows its target velocity (enabled, PV mode, operational)."""
        return (self.state is co.DriveState.OPERATION_ENABLED
                and self.mode == co.MODE_PROFILE_VELOCITY and self.nmt is co.NmtState.OPERATIONAL)

    def _reference_velocity(self) -> float:
        return float(self.target_velocity) if self._following() else 0.0

    def advance(self, now: float) -> None:
        """Integrate the motor from the previous call to ``now``.

        Each substep is exact: for the unsaturated lag v -> V + (v - V) e^{-h/tau} with
        x advanced by the integral V h + (v - V) tau (1 - e^{-h/tau}); when the lag would
        demand more than the acceleration limit, constant acceleration at the limit.
        """
        if self._last_time is None:
            self._last_time = now
            return
        span = now - self._last_time
        if span <= 0:
            return
        self._last_time = now
        steps = max(1, math.ceil(span / SUBSTEP_S))
        h = span / steps
        if self._following():
            reference = float(self.target_velocity)
            decay = math.exp(-h / self.tau)
            for _ in range(steps):
                self._lag_step(reference, h, decay)
        else:                       # quick stop, fault reaction, disabled: ramp to zero
            for _ in range(steps):
                self._ramp_step(h)

    def _lag_step(self, reference: float, h: float, decay: float) -> None:
        v = self.velocity
        if abs(reference - v) <= self.acceleration_limit * self.tau:
            gap = v - reference
            self.velocity = reference + gap * decay
            self.position += reference * h + gap * self.tau * (1.0 - decay)
            self.acceleration = (self.velocity - v) / h
            return
        a = math.copysign(self.acceleration_limit, reference - v)
        self._constant_acceleration(a, h)

    def _ramp_step(self, h: float) -> None:
        v = self.velocity
        if abs(v) <= self.quick_stop_deceleration * h:
            t_stop = abs(v) / self.quick_stop_deceleration
            self.position += 0.5 * v * t_stop
            self.velocity = 0.0
            self.acceleration = -v / h
            return
        self._constant_acceleration(-math.copysign(self.quick_stop_deceleration, v), h)

    def _constant_acceleration(self, a: float, h: float) -> None:
        self.position += self.velocity * h + 0.5 * a * h * h
        self.velocity += a * h
        self.acceleration = a


class SimulatedAmplifierBank:
    """Several simulated amplifiers on one bus connection, polled or on their own thread."""

    def __init__(self, bus: can.BusABC, amplifiers: Sequence[SimulatedAmplifier],
                 clock: Callable[[], float] = time.monotonic):
        self.bus = bus
        self.amplifiers = list(amplifiers)
        self._by_node = {a.node_id: a for a in self.amplifiers}
        self.decoder = codec.FrameDecoder(self._by_node, role='device')
        self.clock = clock
        self.ignored_frames = 0           # frames for other nodes, or malformed
        self.frames_sent = 0
        self._thread: threading.Thread | None = None
        self._running = False
        self._lock = threading.Lock()

    @classmethod
    def for_joints(cls, bus: can.BusABC, joints: Sequence[JointConfig],
                   dynamics: Sequence[AmplifierDynamics],
                   clock: Callable[[], float] = time.monotonic,
                   sync_timeout_s: float = 0.1) -> SimulatedAmplifierBank:
        """Return a bank with one amplifier per joint (same node ids and scaling)."""
        amps = [SimulatedAmplifier(j.node_id, j.counts_per_unit, d, j.position_offset,
                                   sync_timeout_s) for j, d in zip(joints, dynamics)]
        return cls(bus, amps, clock)

    def amplifier(self, node_id: int) -> SimulatedAmplifier:
        """Return the amplifier with ``node_id``."""
        return self._by_node[node_id]

    def power_on(self) -> None:
        """Boot every amplifier (each sends its boot-up message)."""
        with self._lock:
            now = self.clock()
            for amp in self.amplifiers:
                amp.advance(now)
                self._send_all(amp.boot(now))

    def poll(self) -> int:
        """Handle every frame waiting on the bus and what is due; return frames handled."""
        with self._lock:
            handled = 0
            while True:
                msg = self.bus.recv(timeout=0.0)
                if msg is None:
                    break
                handled += 1
                self._handle(msg, self.clock())
            self._tick(self.clock())
            return handled

    def true_positions(self) -> list[float]:
        """Return every amplifier's true position in joint units (bank order)."""
        return [a.joint_position for a in self.amplifiers]

    def true_velocities(self) -> list[float]:
        """Return every amplifier's true velocity in joint units per second."""
        return [a.joint_velocity for a in self.amplifiers]

    def start(self, thread_setup: Callable[[], None] | None = None) -> None:
        """Run the bank on a background thread (wall-clock time).

        ``thread_setup`` runs first on that thread (e.g. its real-time priority).
        """
        if self._thread is not None:
            return
        self._running = True
        self._thread = threading.Thread(target=self._run, args=(thread_setup,),
                                        name='sim-amplifiers', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the background thread (if running)."""
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None

    def _run(self, thread_setup: Callable[[], None] | None = None) -> None:
        if thread_setup is not None:
            thread_setup()
        while self._running:
            now = self.clock()
            wait = min([a.next_event_time for a in self.amplifiers] + [now + 0.005]) - now
            try:
                msg = self.bus.recv(timeout=max(wait, 0.0))
            except can.CanError:
                msg = None
                time.sleep(0.001)
            with self._lock:
                if msg is not None:
                    self._handle(msg, self.clock())
                self._tick(self.clock())

    def _handle(self, msg: can.Message, now: float) -> None:
        if msg.is_error_frame:
            return
        try:
            frame = self.decoder.decode(msg)
        except codec.FrameError:
            self.ignored_frames += 1
            return
        if isinstance(frame, codec.Sync):
            targets = self.amplifiers
        elif isinstance(frame, codec.Nmt):
            targets = (self.amplifiers if frame.node_id == 0
                       else [self._by_node[frame.node_id]] if frame.node_id in self._by_node
                       else [])
        else:
            targets = [self._by_node[frame.node_id]]
        for amp in targets:
            self._send_all(amp.handle(frame, now))

    def _tick(self, now: float) -> None:
        for amp in self.amplifiers:
            self._send_all(amp.tick(now))

    def _send_all(self, messages: list[can.Message]) -> None:
        for msg in messages:
            try:
                self.bus.send(msg)
                self.frames_sent += 1
            except can.CanError:
                pass                       # the simulated drive does not care

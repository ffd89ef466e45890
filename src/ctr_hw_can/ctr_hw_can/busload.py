"""Bus-load arithmetic for the motor loop (classic CAN, 11-bit identifiers).

A classic CAN data frame with n data bytes is 47 + 8n bits on the wire before bit stuffing
(SOF 1, identifier 11, RTR 1, IDE 1, r0 1, DLC 4, data 8n, CRC 15, CRC delimiter 1, ACK 2,
EOF 7, intermission 3 = 47 + 8n). Bit stuffing adds at most about 20 % (the project's design
card); the exact worst case is floor((34 + 8n - 1) / 4) stuff bits over the 34 + 8n stuffed
bits (Davis et al., "Controller Area Network (CAN) schedulability analysis", 2007, eq. 1),
which is 17-22 % for 0-8 data bytes. The limit check uses the design card's 20 %.

One motor cycle puts on the bus: one SYNC (0 bytes), one RPDO1 command (6 bytes) and one
TPDO1 feedback per drive (8 bytes by default: statusword, position, torque actual; the bus
description may map other objects). Each drive also sends a 1-byte heartbeat per heartbeat
period, and the master one per master heartbeat period. For five drives: 47 + 5 * (95 + 111)
= 1,077 bits a cycle, 1,292 with stuffing.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

from ctr_hw_can.codec import (
    HEARTBEAT_LENGTH,
    RPDO1_LENGTH,
    SYNC_LENGTH,
    TPDO1_LENGTH,
)
from ctr_models.errors import CtrInputError

FRAME_OVERHEAD_BITS = 47
STUFFED_OVERHEAD_BITS = 34          # SOF .. CRC: the part of the frame that is bit-stuffed
WORST_CASE_STUFFING_FACTOR = 1.2    # design card: worst-case stuffing about +20 %
DEFAULT_LOAD_LIMIT = 0.70


class BusLoadError(CtrInputError):
    """A configuration whose bus load exceeds the limit; ``field`` names the parameter."""

    def __init__(self, field: str, reason: str):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason


def _check_data_bytes(data_bytes: int) -> None:
    if not 0 <= data_bytes <= 8:
        raise ValueError(f'data_bytes: a classic CAN frame carries 0-8 bytes, got {data_bytes}')


def frame_bits(data_bytes: int, worst_case_stuffing: bool = False) -> float:
    """Return the bits of one classic data frame: 47 + 8n, times 1.2 for worst-case stuffing."""
    _check_data_bytes(data_bytes)
    bits = FRAME_OVERHEAD_BITS + 8 * data_bytes
    return bits * WORST_CASE_STUFFING_FACTOR if worst_case_stuffing else float(bits)


def exact_worst_case_frame_bits(data_bytes: int) -> int:
    """Return 47 + 8n + floor((34 + 8n - 1) / 4): the exact worst-case stuffed frame length."""
    _check_data_bytes(data_bytes)
    stuffed = STUFFED_OVERHEAD_BITS + 8 * data_bytes
    return FRAME_OVERHEAD_BITS + 8 * data_bytes + (stuffed - 1) // 4


def motor_cycle_frames(n_drives: int, tpdo_lengths: Sequence[int] | None = None) -> list[int]:
    """Return the data lengths of the frames one motor cycle sends: SYNC, RPDO1s, TPDO1s."""
    if n_drives < 1:
        raise ValueError(f'n_drives: need at least one drive, got {n_drives}')
    tpdos = list(tpdo_lengths) if tpdo_lengths is not None else [TPDO1_LENGTH] * n_drives
    if len(tpdos) != n_drives:
        raise ValueError(f'tpdo_lengths: one per drive ({n_drives}), got {len(tpdos)}')
    return [SYNC_LENGTH] + [RPDO1_LENGTH] * n_drives + tpdos


def traffic_bits(frame_lengths: Sequence[int], worst_case_stuffing: bool = False) -> float:
    """Return the total bits of frames with the given data lengths."""
    return sum(frame_bits(n, worst_case_stuffing) for n in frame_lengths)


@dataclass(frozen=True)
class BusLoadReport:
    """Bus load of a motor-loop configuration (loads are fractions of the bitrate)."""

    n_drives: int
    motor_loop_rate_hz: float
    bitrate: float
    heartbeat_period_s: float
    bits_per_cycle: float
    bits_per_cycle_worst: float
    periodic_bits_per_s_worst: float
    load: float                 # nominal (no stuffing)
    load_worst: float           # worst-case stuffing: what the limit applies to
    limit: float
    max_rate_hz: float          # highest motor-loop rate within the limit

    @property
    def within_limit(self) -> bool:
        """True when the worst-case load does not exceed the limit."""
        return self.load_worst <= self.limit

    def format(self) -> str:
        """Return a human-readable summary."""
        return (f'{self.n_drives} drives at {self.motor_loop_rate_hz:g} Hz on '
                f'{self.bitrate / 1e3:g} kbit/s: {self.bits_per_cycle:.0f} bits/cycle '
                f'({self.bits_per_cycle_worst:.0f} worst-case stuffed), load '
                f'{100 * self.load:.1f} % nominal, {100 * self.load_worst:.1f} % worst case '
                f'(limit {100 * self.limit:.0f} %, max {self.max_rate_hz:.0f} Hz)')


def bus_load(n_drives: int, motor_loop_rate_hz: float, bitrate: float = 1_000_000,
             heartbeat_period_s: float = 0.1,
             limit: float = DEFAULT_LOAD_LIMIT, tpdo_lengths: Sequence[int] | None = None,
             master_heartbeat_period_s: float = 0.0) -> BusLoadReport:
    """Return the bus load of ``n_drives`` at ``motor_loop_rate_hz`` (heartbeats included)."""
    if not motor_loop_rate_hz > 0:
        raise ValueError(f'motor_loop_rate_hz: must be > 0, got {motor_loop_rate_hz}')
    if not bitrate > 0:
        raise ValueError(f'bitrate: must be > 0, got {bitrate}')
    if not heartbeat_period_s > 0:
        raise ValueError(f'heartbeat_period_s: must be > 0, got {heartbeat_period_s}')
    if not 0 < limit <= 1:
        raise ValueError(f'bus_load_limit: must be in (0, 1], got {limit}')
    frames = motor_cycle_frames(n_drives, tpdo_lengths)
    per_cycle = traffic_bits(frames)
    per_cycle_worst = traffic_bits(frames, worst_case_stuffing=True)
    beats = n_drives / heartbeat_period_s + (
        1.0 / master_heartbeat_period_s if master_heartbeat_period_s > 0 else 0.0)
    periodic = beats * frame_bits(HEARTBEAT_LENGTH)
    periodic_worst = beats * frame_bits(HEARTBEAT_LENGTH, True)
    max_rate = max(0.0, (limit * bitrate - periodic_worst) / per_cycle_worst)
    return BusLoadReport(
        n_drives=n_drives, motor_loop_rate_hz=float(motor_loop_rate_hz), bitrate=float(bitrate),
        heartbeat_period_s=heartbeat_period_s, bits_per_cycle=per_cycle,
        bits_per_cycle_worst=per_cycle_worst, periodic_bits_per_s_worst=periodic_worst,
        load=(per_cycle * motor_loop_rate_hz + periodic) / bitrate,
        load_worst=(per_cycle_worst * motor_loop_rate_hz + periodic_worst) / bitrate,
        limit=limit, max_rate_hz=max_rate)


def check_bus_load(n_drives: int, motor_loop_rate_hz: float, bitrate: float = 1_000_000,
                   heartbeat_period_s: float = 0.1,
                   limit: float = DEFAULT_LOAD_LIMIT, tpdo_lengths: Sequence[int] | None = None,
                   master_heartbeat_period_s: float = 0.0) -> BusLoadReport:
    """Return :func:`bus_load`'s report, or raise :class:`BusLoadError` over the limit."""
    report = bus_load(n_drives, motor_loop_rate_hz, bitrate, heartbeat_period_s, limit,
                      tpdo_lengths, master_heartbeat_period_s)
    if not report.within_limit:
        raise BusLoadError(
            'motor_loop_rate_hz',
            f'{motor_loop_rate_hz:g} Hz with {n_drives} drives puts '
            f'{100 * report.load_worst:.1f} % worst-case load on a {bitrate / 1e3:g} kbit/s bus, '
            f'over the {100 * limit:.0f} % limit (bus_load_limit); the highest rate within the '
            f'limit is {math.floor(report.max_rate_hz)} Hz')
    return report


class TrafficMeter:
    """Bits of the frames one node sent and received, for a measured-load figure.

    Counts 47 + 8n per frame (no stuffing: the real stuffing depends on the bits). The
    virtual bus models no timing, so this is what the protocol put on the bus, not a
    measurement of the wire.
    """

    def __init__(self, bitrate: float):
        self.bitrate = float(bitrate)
        self.total_bits = 0
        self._window_bits = 0
        self._window_start: float | None = None

    def add(self, data_bytes: int) -> None:
        """Count one frame of ``data_bytes`` bytes."""
        bits = FRAME_OVERHEAD_BITS + 8 * data_bytes
        self.total_bits += bits
        self._window_bits += bits

    def take_load(self, now: float) -> float:
        """Return the load since the previous call (fraction of the bitrate) and restart."""
        if self._window_start is None or now <= self._window_start:
            self._window_start = now
            self._window_bits = 0
            return 0.0
        load = self._window_bits / ((now - self._window_start) * self.bitrate)
        self._window_start = now
        self._window_bits = 0
        return load

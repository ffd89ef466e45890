"""Typed CAN frames of the drive protocol: encode to and decode from python-can messages.

Each frame of the protocol (see ``docs/ctr_hw_can.md``) is a small NamedTuple. ``encode``
turns one into a :class:`can.Message`; a :class:`FrameDecoder` turns a received message back
into one, or raises :class:`FrameError` whose ``reason`` is one of :data:`FRAME_ERROR_REASONS`
(the driver counts them by reason and carries on). This is the motor loop's path; SDO
transfers of the start-up configuration go through the ``canopen`` package instead
(:mod:`ctr_hw_can.configure`), which gets the raw SDO responses (:class:`SdoFrame`).

PDO layout (little endian, CiA 301 7.4.7), written into the drives' mapping objects at
start-up (:class:`PdoLayout`):

* RPDO1 ``0x200 + id`` (6 bytes): controlword u16 (0x6040), target velocity i32 (0x60FF).
* TPDO1 ``0x180 + id``: statusword u16 (0x6041), position actual i32 (0x6064), and what the
  bus description adds (torque actual i16 0x6077 by default: 8 bytes).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
import struct
from typing import NamedTuple

import can

from ctr_hw_can import cia402 as co
from ctr_models.errors import CtrInputError

RPDO1_LENGTH = 6
TPDO1_LENGTH = 8          # the default feedback layout (statusword, position, torque)
SDO_LENGTH = 8
EMCY_LENGTH = 8
HEARTBEAT_LENGTH = 1
NMT_LENGTH = 2
SYNC_LENGTH = 0

_RPDO1 = struct.Struct('<Hi')
_EMCY = struct.Struct('<HB5s')

INT32_MAX = 2**31 - 1
INT32_MIN = -2**31

FRAME_ERROR_REASONS = (
    'wrong_length',     # data length does not match the frame type
    'unknown_id',       # identifier not expected by this end of the protocol
    'extended_id',      # 29-bit identifier (the protocol uses 11-bit ones)
    'remote_frame',     # RTR frame (not used by the protocol)
    'bad_content',      # right id and length, invalid content (NMT state)
)


class FrameError(CtrInputError):
    """A received frame that does not belong to the protocol; ``reason`` names why."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail


# --- PDO layouts ------------------------------------------------------------------------------

# Objects a PDO of this protocol may map: index -> (subindex, struct code).
PDO_OBJECTS = {
    co.OD_CONTROLWORD: (0, 'H'), co.OD_STATUSWORD: (0, 'H'), co.OD_TARGET_VELOCITY: (0, 'i'),
    co.OD_POSITION_ACTUAL: (0, 'i'), co.OD_VELOCITY_ACTUAL: (0, 'i'),
    co.OD_TORQUE_ACTUAL: (0, 'h'), co.OD_CURRENT_ACTUAL: (0, 'h'), co.OD_ERROR_CODE: (0, 'H'),
    co.OD_MODES_OF_OPERATION_DISPLAY: (0, 'b'), co.OD_ERROR_REGISTER: (0, 'B'),
}


@dataclass(frozen=True)
class PdoLayout:
    """The objects one PDO carries, in order, and their packing."""

    indices: tuple[int, ...]

    def __post_init__(self):
        unknown = [f'0x{i:04X}' for i in self.indices if i not in PDO_OBJECTS]
        if unknown:
            raise ValueError(f'PDO objects {unknown} are not supported (supported: '
                             f'{sorted(f"0x{i:04X}" for i in PDO_OBJECTS)})')
        if len(set(self.indices)) != len(self.indices):
            raise ValueError(f'PDO maps an object twice: {[hex(i) for i in self.indices]}')
        if self.struct.size > 8:
            raise ValueError(f'PDO of {self.struct.size} bytes: a classic frame carries 8')

    @property
    def struct(self) -> struct.Struct:
        """The struct packing the mapped objects (little endian)."""
        return struct.Struct('<' + ''.join(PDO_OBJECTS[i][1] for i in self.indices))

    @property
    def length(self) -> int:
        """Data bytes of the PDO."""
        return self.struct.size

    def mapping_entries(self) -> list[int]:
        """Return the mapping-object values (index << 16 | subindex << 8 | bits)."""
        return [i << 16 | PDO_OBJECTS[i][0] << 8 | 8 * struct.calcsize('<' + PDO_OBJECTS[i][1])
                for i in self.indices]

    def position_of(self, index: int) -> int | None:
        """Return where ``index`` sits among the unpacked values (None when unmapped)."""
        return self.indices.index(index) if index in self.indices else None


RPDO1_LAYOUT = PdoLayout((co.OD_CONTROLWORD, co.OD_TARGET_VELOCITY))
DEFAULT_TPDO1_LAYOUT = PdoLayout((co.OD_STATUSWORD, co.OD_POSITION_ACTUAL,
                                  co.OD_TORQUE_ACTUAL))


def decode_mapping_entry(value: int) -> tuple[int, int, int]:
    """Return (index, subindex, bits) of a mapping-object value."""
    return value >> 16, (value >> 8) & 0xFF, value & 0xFF


# --- typed frames -----------------------------------------------------------------------------


class Sync(NamedTuple):
    """SYNC object (COB-ID 0x080, no data)."""


class Nmt(NamedTuple):
    """NMT module control: ``command`` for ``node_id`` (0 = all nodes)."""

    command: int
    node_id: int


class Heartbeat(NamedTuple):
    """Heartbeat (or boot-up when ``state`` is BOOT_UP) of ``node_id``."""

    node_id: int
    state: co.NmtState


class Emergency(NamedTuple):
    """EMCY object of ``node_id``: error code, error register, manufacturer bytes."""

    node_id: int
    error_code: int
    error_register: int
    manufacturer: bytes = b'\x00' * 5


class CommandPdo(NamedTuple):
    """RPDO1 of a drive: controlword and target velocity (drive velocity units)."""

    node_id: int
    controlword: int
    target_velocity: int


class FeedbackPdo(NamedTuple):
    """TPDO1 of a drive: statusword, position actual (counts), torque (per mille or None)."""

    node_id: int
    statusword: int
    position: int
    torque: int | None = None


class ReceivedPdo(NamedTuple):
    """An RPDO as a device receives it: the raw data (the device applies its own mapping)."""

    node_id: int
    number: int             # 1..4
    data: bytes


class SdoFrame(NamedTuple):
    """An SDO request (device side) or response (master side), raw 8 data bytes."""

    node_id: int
    data: bytes


Frame = (Sync | Nmt | Heartbeat | Emergency | CommandPdo | FeedbackPdo | ReceivedPdo
         | SdoFrame)


# --- encoding ---------------------------------------------------------------------------------


def _message(arbitration_id: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)


def saturate_int32(value: float) -> int:
    """Round ``value`` to the nearest int32, saturating at the type's range."""
    v = round(value)
    return INT32_MAX if v > INT32_MAX else INT32_MIN if v < INT32_MIN else v


def saturate_int16(value: float) -> int:
    """Round ``value`` to the nearest int16, saturating at the type's range."""
    v = round(value)
    return 32767 if v > 32767 else -32768 if v < -32768 else v


def encode_sync() -> can.Message:
    """Return a SYNC frame."""
    return _message(co.COB_SYNC, b'')


def encode_nmt(command: int, node_id: int) -> can.Message:
    """Return an NMT command frame for ``node_id`` (0 addresses every node)."""
    return _message(co.COB_NMT, bytes((int(command), node_id)))


def encode_command(node_id: int, controlword: int, target_velocity: int) -> can.Message:
    """Return the RPDO1 frame (controlword u16, target velocity i32)."""
    return _message(co.COB_RPDO1 + node_id, _RPDO1.pack(controlword, target_velocity))


def encode_feedback(node_id: int, statusword: int, position: int, torque: int = 0,
                    layout: PdoLayout = DEFAULT_TPDO1_LAYOUT) -> can.Message:
    """Return a TPDO1 frame in ``layout`` (statusword, position, torque; others 0)."""
    values = {co.OD_STATUSWORD: statusword, co.OD_POSITION_ACTUAL: position,
              co.OD_TORQUE_ACTUAL: torque}
    return _message(co.COB_TPDO1 + node_id,
                    layout.struct.pack(*(values.get(i, 0) for i in layout.indices)))


def encode_pdo(cob_id: int, data: bytes) -> can.Message:
    """Return a PDO frame with raw data."""
    return _message(cob_id, bytes(data))


def encode_heartbeat(node_id: int, state: co.NmtState) -> can.Message:
    """Return a heartbeat (or boot-up) frame."""
    return _message(co.COB_HEARTBEAT + node_id, bytes((int(state),)))


def encode_emergency(node_id: int, error_code: int, error_register: int = 0x01,
                     manufacturer: bytes = b'\x00' * 5) -> can.Message:
    """Return an EMCY frame."""
    return _message(co.COB_EMCY + node_id,
                    _EMCY.pack(error_code, error_register, manufacturer))


def encode_sdo(cob_base: int, node_id: int, data: bytes) -> can.Message:
    """Return an SDO frame (request: COB_SDO_RX, response: COB_SDO_TX) of 8 bytes."""
    return _message(cob_base + node_id, bytes(data).ljust(SDO_LENGTH, b'\x00'))


def sdo_expedited_download(index: int, subindex: int, value: int, size: int) -> bytes:
    """Return the 8 data bytes of an expedited SDO download of a ``size``-byte integer."""
    if size not in co.SDO_DOWNLOAD_REQUEST:
        raise ValueError(f'size: expedited SDO carries 1-4 bytes, got {size}')
    data = (value & ((1 << (8 * size)) - 1)).to_bytes(size, 'little').ljust(4, b'\x00')
    return struct.pack('<BHB', co.SDO_DOWNLOAD_REQUEST[size], index, subindex) + data


def sdo_upload_request(index: int, subindex: int) -> bytes:
    """Return the 8 data bytes of an SDO initiate-upload request."""
    return struct.pack('<BHB', co.SDO_UPLOAD_REQUEST, index, subindex) + b'\x00' * 4


# --- decoding ---------------------------------------------------------------------------------

_NMT_STATES = {int(s): s for s in co.NmtState}
_RPDO_FUNCTIONS = {0x200: 1, 0x300: 2, 0x400: 3, 0x500: 4}


def _check_length(name: str, data: bytes, expected: int, arbitration_id: int) -> None:
    if len(data) != expected:
        raise FrameError('wrong_length', f'{name} 0x{arbitration_id:03X} has {len(data)} data '
                         f'bytes, expected {expected}')


@dataclass(frozen=True)
class _Feedback:
    struct: struct.Struct
    statusword: int
    position: int
    torque: int | None


class FrameDecoder:
    """Decode frames for one end of the protocol.

    ``role='master'`` accepts what drives send (TPDO1 in each node's ``feedback_layouts``
    entry, default :data:`DEFAULT_TPDO1_LAYOUT`; EMCY, heartbeat, SDO responses) from
    ``node_ids``; ``role='device'`` accepts what a master sends (NMT, SYNC, RPDOs, SDO
    requests) to ``node_ids`` and any node's heartbeat (heartbeat consumers). Anything else
    raises :class:`FrameError`.
    """

    def __init__(self, node_ids: Iterable[int], role: str = 'master',
                 feedback_layouts: Mapping[int, PdoLayout] | None = None):
        if role not in ('master', 'device'):
            raise ValueError(f"role: expected 'master' or 'device', got {role!r}")
        self.role = role
        self.node_ids = frozenset(node_ids)
        for node_id in self.node_ids:
            if not co.MIN_NODE_ID <= node_id <= co.MAX_NODE_ID:
                raise ValueError(f'node_ids: {node_id} is outside 1..127')
        layouts = feedback_layouts or {}
        self._feedback = {}
        for node_id in self.node_ids:
            layout = layouts.get(node_id, DEFAULT_TPDO1_LAYOUT)
            for required in (co.OD_STATUSWORD, co.OD_POSITION_ACTUAL):
                if layout.position_of(required) is None:
                    raise ValueError(f'feedback layout of node {node_id}: must map '
                                     f'0x{required:04X}')
            self._feedback[node_id] = _Feedback(
                layout.struct, layout.position_of(co.OD_STATUSWORD),
                layout.position_of(co.OD_POSITION_ACTUAL),
                layout.position_of(co.OD_TORQUE_ACTUAL))
        self._decode_for_role = (self._decode_master if role == 'master'
                                 else self._decode_device)

    def decode(self, msg: can.Message) -> Frame:
        """Return the typed frame carried by ``msg``; raise :class:`FrameError` otherwise."""
        if msg.is_extended_id:
            raise FrameError('extended_id', f'29-bit identifier 0x{msg.arbitration_id:08X}')
        if msg.is_remote_frame:
            raise FrameError('remote_frame', f'remote frame 0x{msg.arbitration_id:03X}')
        return self._decode_for_role(msg.arbitration_id, bytes(msg.data))

    @staticmethod
    def _heartbeat(node_id: int, data: bytes, arbitration_id: int) -> Heartbeat:
        _check_length('heartbeat', data, HEARTBEAT_LENGTH, arbitration_id)
        state = _NMT_STATES.get(data[0])
        if state is None:
            raise FrameError('bad_content', f'heartbeat 0x{arbitration_id:03X} reports '
                             f'unknown NMT state 0x{data[0]:02X}')
        return Heartbeat(node_id, state)

    def _decode_master(self, arbitration_id: int, data: bytes) -> Frame:
        function = arbitration_id & 0x780
        node_id = arbitration_id & 0x07F
        if node_id not in self.node_ids:
            raise FrameError('unknown_id', f'identifier 0x{arbitration_id:03X}')
        if function == co.COB_TPDO1:
            feedback = self._feedback[node_id]
            _check_length('TPDO1', data, feedback.struct.size, arbitration_id)
            values = feedback.struct.unpack(data)
            return FeedbackPdo(node_id, values[feedback.statusword], values[feedback.position],
                               None if feedback.torque is None else values[feedback.torque])
        if function == co.COB_HEARTBEAT:
            return self._heartbeat(node_id, data, arbitration_id)
        if function == co.COB_EMCY:
            _check_length('EMCY', data, EMCY_LENGTH, arbitration_id)
            code, register, manufacturer = _EMCY.unpack(data)
            return Emergency(node_id, code, register, manufacturer)
        if function == co.COB_SDO_TX:
            _check_length('SDO response', data, SDO_LENGTH, arbitration_id)
            return SdoFrame(node_id, data)
        raise FrameError('unknown_id', f'identifier 0x{arbitration_id:03X}')

    def _decode_device(self, arbitration_id: int, data: bytes) -> Frame:
        if arbitration_id == co.COB_SYNC:
            # CiA 301 allows a 1-byte SYNC counter; this protocol sends none.
            if len(data) > 1:
                _check_length('SYNC', data, SYNC_LENGTH, arbitration_id)
            return Sync()
        if arbitration_id == co.COB_NMT:
            _check_length('NMT', data, NMT_LENGTH, arbitration_id)
            return Nmt(data[0], data[1])
        function = arbitration_id & 0x780
        node_id = arbitration_id & 0x07F
        if function == co.COB_HEARTBEAT and node_id and node_id not in self.node_ids:
            return self._heartbeat(node_id, data, arbitration_id)     # e.g. the master's
        if node_id not in self.node_ids:
            raise FrameError('unknown_id', f'identifier 0x{arbitration_id:03X}')
        if function in _RPDO_FUNCTIONS:
            return ReceivedPdo(node_id, _RPDO_FUNCTIONS[function], data)
        if function == co.COB_SDO_RX:
            _check_length('SDO request', data, SDO_LENGTH, arbitration_id)
            return SdoFrame(node_id, data)
        raise FrameError('unknown_id', f'identifier 0x{arbitration_id:03X}')


def decode_command(data: bytes) -> CommandPdo | None:
    """Return RPDO1's content in the fixed layout, or None for the wrong length."""
    if len(data) != RPDO1_LENGTH:
        return None
    return CommandPdo(0, *_RPDO1.unpack(data))


class FrameErrorCounts:
    """Counts of rejected frames by reason, with the last rejection's text."""

    def __init__(self):
        self.counts = dict.fromkeys(FRAME_ERROR_REASONS, 0)
        self.last_detail = ''

    def record(self, error: FrameError) -> None:
        """Count one rejected frame."""
        self.counts[error.reason] += 1
        self.last_detail = str(error)

    @property
    def total(self) -> int:
        """Total rejected frames."""
        return sum(self.counts.values())


"""Typed CAN frames of the drive protocol: encode to and decode from python-can messages.

Each frame of the protocol (see ``docs/ctr_hw_can.md``) is a small NamedTuple. ``encode``
turns one into a :class:`can.Message`; a :class:`FrameDecoder` turns a received message back
into one, or raises :class:`FrameError` whose ``reason`` is one of :data:`FRAME_ERROR_REASONS`
(the driver counts them by reason and carries on).

PDO layout (little endian, CiA 301 7.4.7):

* RPDO1 ``0x200 + id`` (6 bytes): controlword u16 (0x6040), target velocity i32 (0x60FF).
* TPDO1 ``0x180 + id`` (8 bytes): statusword u16 (0x6041), position actual i32 (0x6064),
  current actual i16 (0x6078).
"""
from __future__ import annotations

from collections.abc import Iterable
import struct
from typing import NamedTuple

import can

from ctr_hw_can import cia402 as co

RPDO1_LENGTH = 6
TPDO1_LENGTH = 8
SDO_LENGTH = 8
EMCY_LENGTH = 8
HEARTBEAT_LENGTH = 1
NMT_LENGTH = 2
SYNC_LENGTH = 0

_RPDO1 = struct.Struct('<Hi')
_TPDO1 = struct.Struct('<Hih')
_SDO = struct.Struct('<BHB4s')
_EMCY = struct.Struct('<HB5s')

INT32_MAX = 2**31 - 1
INT32_MIN = -2**31

FRAME_ERROR_REASONS = (
    'wrong_length',     # data length does not match the frame type
    'unknown_id',       # identifier not expected by this end of the protocol
    'extended_id',      # 29-bit identifier (the protocol uses 11-bit ones)
    'remote_frame',     # RTR frame (not used by the protocol)
    'bad_content',      # right id and length, invalid content (NMT state, SDO specifier)
)


class FrameError(ValueError):
    """A received frame that does not belong to the protocol; ``reason`` names why."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail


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
    """RPDO1 of a drive: controlword and target velocity (counts/s)."""

    node_id: int
    controlword: int
    target_velocity: int


class FeedbackPdo(NamedTuple):
    """TPDO1 of a drive: statusword, position actual (counts), current actual (per mille)."""

    node_id: int
    statusword: int
    position: int
    current: int


class SdoRequest(NamedTuple):
    """Expedited SDO client request (download when ``command`` is in SDO_DOWNLOAD_REQUEST)."""

    node_id: int
    command: int
    index: int
    subindex: int
    data: bytes


class SdoResponse(NamedTuple):
    """Expedited SDO server response (download ack, upload data, or abort)."""

    node_id: int
    command: int
    index: int
    subindex: int
    data: bytes

    @property
    def is_abort(self) -> bool:
        """True when the server aborted the transfer."""
        return self.command == co.SDO_ABORT

    @property
    def abort_code(self) -> int:
        """SDO abort code (only meaningful when :attr:`is_abort`)."""
        return int.from_bytes(self.data, 'little')


Frame = Sync | Nmt | Heartbeat | Emergency | CommandPdo | FeedbackPdo | SdoRequest | SdoResponse


# --- encoding ---------------------------------------------------------------------------------


def _message(arbitration_id: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)


def saturate_int32(value: float) -> int:
    """Round ``value`` to the nearest int32, saturating at the type's range."""
    v = round(value)
    return INT32_MAX if v > INT32_MAX else INT32_MIN if v < INT32_MIN else v


def encode_sync() -> can.Message:
    """Return a SYNC frame."""
    return _message(co.COB_SYNC, b'')


def encode_nmt(command: int, node_id: int) -> can.Message:
    """Return an NMT command frame for ``node_id`` (0 addresses every node)."""
    return _message(co.COB_NMT, bytes((int(command), node_id)))


def encode_command(node_id: int, controlword: int, target_velocity: int) -> can.Message:
    """Return the RPDO1 frame (controlword u16, target velocity i32 counts/s)."""
    return _message(co.COB_RPDO1 + node_id, _RPDO1.pack(controlword, target_velocity))


def encode_feedback(node_id: int, statusword: int, position: int, current: int) -> can.Message:
    """Return the TPDO1 frame (statusword u16, position i32 counts, current i16)."""
    return _message(co.COB_TPDO1 + node_id, _TPDO1.pack(statusword, position, current))


def encode_heartbeat(node_id: int, state: co.NmtState) -> can.Message:
    """Return a heartbeat (or boot-up) frame."""
    return _message(co.COB_HEARTBEAT + node_id, bytes((int(state),)))


def encode_emergency(node_id: int, error_code: int, error_register: int = 0x01,
                     manufacturer: bytes = b'\x00' * 5) -> can.Message:
    """Return an EMCY frame."""
    return _message(co.COB_EMCY + node_id,
                    _EMCY.pack(error_code, error_register, manufacturer))


def encode_sdo_download(node_id: int, index: int, subindex: int, value: int,
                        size: int) -> can.Message:
    """Return an expedited SDO download (write) request of a ``size``-byte integer."""
    if size not in co.SDO_DOWNLOAD_REQUEST:
        raise ValueError(f'size: expedited SDO carries 1-4 bytes, got {size}')
    data = (value & ((1 << (8 * size)) - 1)).to_bytes(size, 'little').ljust(4, b'\x00')
    return _message(co.COB_SDO_RX + node_id,
                    _SDO.pack(co.SDO_DOWNLOAD_REQUEST[size], index, subindex, data))


def encode_sdo_upload_request(node_id: int, index: int, subindex: int) -> can.Message:
    """Return an SDO upload (read) request."""
    return _message(co.COB_SDO_RX + node_id,
                    _SDO.pack(co.SDO_UPLOAD_REQUEST, index, subindex, b'\x00' * 4))


def encode_sdo_response(node_id: int, command: int, index: int, subindex: int,
                        data: bytes = b'\x00' * 4) -> can.Message:
    """Return an SDO server response (download ack, upload data or abort)."""
    return _message(co.COB_SDO_TX + node_id,
                    _SDO.pack(command, index, subindex, data.ljust(4, b'\x00')[:4]))


# --- decoding ---------------------------------------------------------------------------------

_NMT_STATES = {int(s): s for s in co.NmtState}
_SDO_RESPONSE_COMMANDS = ({co.SDO_DOWNLOAD_RESPONSE, co.SDO_ABORT}
                          | set(co.SDO_UPLOAD_RESPONSE))
_SDO_REQUEST_COMMANDS = set(co.SDO_DOWNLOAD_REQUEST.values()) | {co.SDO_UPLOAD_REQUEST}


def _check_length(name: str, data: bytes, expected: int, arbitration_id: int) -> None:
    if len(data) != expected:
        raise FrameError('wrong_length', f'{name} 0x{arbitration_id:03X} has {len(data)} data '
                         f'bytes, expected {expected}')


class FrameDecoder:
    """Decode frames for one end of the protocol.

    ``role='master'`` accepts what drives send (TPDO1, EMCY, heartbeat, SDO responses) from
    ``node_ids``; ``role='device'`` accepts what a master sends (NMT, SYNC, RPDO1, SDO
    requests) to ``node_ids``. Anything else raises :class:`FrameError`.
    """

    def __init__(self, node_ids: Iterable[int], role: str = 'master'):
        if role not in ('master', 'device'):
            raise ValueError(f"role: expected 'master' or 'device', got {role!r}")
        self.role = role
        self.node_ids = frozenset(node_ids)
        for node_id in self.node_ids:
            if not co.MIN_NODE_ID <= node_id <= co.MAX_NODE_ID:
                raise ValueError(f'node_ids: {node_id} is outside 1..127')
        self._decode_for_role = (self._decode_master if role == 'master'
                                 else self._decode_device)

    def decode(self, msg: can.Message) -> Frame:
        """Return the typed frame carried by ``msg``; raise :class:`FrameError` otherwise."""
        if msg.is_extended_id:
            raise FrameError('extended_id', f'29-bit identifier 0x{msg.arbitration_id:08X}')
        if msg.is_remote_frame:
            raise FrameError('remote_frame', f'remote frame 0x{msg.arbitration_id:03X}')
        return self._decode_for_role(msg.arbitration_id, bytes(msg.data))

    def _decode_master(self, arbitration_id: int, data: bytes) -> Frame:
        function = arbitration_id & 0x780
        node_id = arbitration_id & 0x07F
        if node_id not in self.node_ids:
            raise FrameError('unknown_id', f'identifier 0x{arbitration_id:03X}')
        if function == co.COB_TPDO1:
            _check_length('TPDO1', data, TPDO1_LENGTH, arbitration_id)
            return FeedbackPdo(node_id, *_TPDO1.unpack(data))
        if function == co.COB_HEARTBEAT:
            _check_length('heartbeat', data, HEARTBEAT_LENGTH, arbitration_id)
            state = _NMT_STATES.get(data[0])
            if state is None:
                raise FrameError('bad_content', f'heartbeat 0x{arbitration_id:03X} reports '
                                 f'unknown NMT state 0x{data[0]:02X}')
            return Heartbeat(node_id, state)
        if function == co.COB_EMCY:
            _check_length('EMCY', data, EMCY_LENGTH, arbitration_id)
            code, register, manufacturer = _EMCY.unpack(data)
            return Emergency(node_id, code, register, manufacturer)
        if function == co.COB_SDO_TX:
            _check_length('SDO response', data, SDO_LENGTH, arbitration_id)
            command, index, subindex, payload = _SDO.unpack(data)
            if command not in _SDO_RESPONSE_COMMANDS:
                raise FrameError('bad_content', f'SDO response 0x{arbitration_id:03X} has '
                                 f'command specifier 0x{command:02X}')
            return SdoResponse(node_id, command, index, subindex, payload)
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
        if node_id not in self.node_ids:
            raise FrameError('unknown_id', f'identifier 0x{arbitration_id:03X}')
        if function == co.COB_RPDO1:
            _check_length('RPDO1', data, RPDO1_LENGTH, arbitration_id)
            return CommandPdo(node_id, *_RPDO1.unpack(data))
        if function == co.COB_SDO_RX:
            _check_length('SDO request', data, SDO_LENGTH, arbitration_id)
            command, index, subindex, payload = _SDO.unpack(data)
            if command not in _SDO_REQUEST_COMMANDS:
                raise FrameError('bad_content', f'SDO request 0x{arbitration_id:03X} has '
                                 f'command specifier 0x{command:02X}')
            return SdoRequest(node_id, command, index, subindex, payload)
        raise FrameError('unknown_id', f'identifier 0x{arbitration_id:03X}')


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

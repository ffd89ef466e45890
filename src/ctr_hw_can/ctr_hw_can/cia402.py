"""CANopen (CiA 301) and drive profile (CiA 402) constants and state logic.

Only the subset the CTR driver uses is here: NMT, SYNC, EMCY, heartbeat, expedited SDO,
one receive PDO (controlword 0x6040 + target velocity 0x60FF) and one transmit PDO
(statusword 0x6041 + position actual value 0x6064 + current actual value 0x6078) per drive,
in profile velocity mode (0x6060 = 3).

The master side uses :func:`decode_statusword` and :func:`controlword_toward`; the drive side
(the simulated amplifier) uses :func:`apply_controlword` and :func:`statusword_for`.
"""
from __future__ import annotations

import enum

# --- CiA 301 COB-ID function codes (11-bit identifiers: function code + node id) -------------
COB_NMT = 0x000
COB_SYNC = 0x080
COB_EMCY = 0x080          # + node id (1..127)
COB_TPDO1 = 0x180         # drive -> master, + node id
COB_RPDO1 = 0x200         # master -> drive, + node id
COB_SDO_TX = 0x580        # server (drive) -> client (master), + node id
COB_SDO_RX = 0x600        # client (master) -> server (drive), + node id
COB_HEARTBEAT = 0x700     # + node id

MIN_NODE_ID = 1
MAX_NODE_ID = 127

# --- Object dictionary indices used --------------------------------------------------------
OD_DEVICE_TYPE = 0x1000
OD_HEARTBEAT_PRODUCER_TIME = 0x1017   # u16, ms
OD_CONTROLWORD = 0x6040               # u16
OD_STATUSWORD = 0x6041                # u16
OD_MODES_OF_OPERATION = 0x6060        # i8
OD_MODES_OF_OPERATION_DISPLAY = 0x6061
OD_POSITION_ACTUAL = 0x6064           # i32, counts
OD_VELOCITY_ACTUAL = 0x606C           # i32, counts/s
OD_CURRENT_ACTUAL = 0x6078            # i16, per mille of rated current
OD_TARGET_VELOCITY = 0x60FF           # i32, counts/s

MODE_PROFILE_VELOCITY = 3

# --- NMT ----------------------------------------------------------------------------------


class NmtCommand(enum.IntEnum):
    """NMT command specifiers (CiA 301 7.2.8.3.1)."""

    START = 0x01
    STOP = 0x02
    ENTER_PRE_OPERATIONAL = 0x80
    RESET_NODE = 0x81
    RESET_COMMUNICATION = 0x82


class NmtState(enum.IntEnum):
    """NMT states as reported in the heartbeat byte (CiA 301 7.2.8.3.2.1)."""

    BOOT_UP = 0x00
    STOPPED = 0x04
    OPERATIONAL = 0x05
    PRE_OPERATIONAL = 0x7F


# --- SDO command specifiers (expedited transfers only) ---------------------------------------
SDO_DOWNLOAD_REQUEST = {1: 0x2F, 2: 0x2B, 3: 0x27, 4: 0x23}   # bytes -> ccs byte, e = s = 1
SDO_DOWNLOAD_RESPONSE = 0x60
SDO_UPLOAD_REQUEST = 0x40
SDO_UPLOAD_RESPONSE = {0x4F: 1, 0x4B: 2, 0x47: 3, 0x43: 4}    # scs byte -> data bytes
SDO_ABORT = 0x80

SDO_ABORT_UNSUPPORTED = 0x05040001        # command specifier not valid or unknown
SDO_ABORT_READ_ONLY = 0x06010002
SDO_ABORT_NO_OBJECT = 0x06020000
SDO_ABORT_VALUE_RANGE = 0x06090030

SDO_ABORT_TEXT = {
    SDO_ABORT_UNSUPPORTED: 'command specifier not valid or unknown',
    SDO_ABORT_READ_ONLY: 'attempt to write a read-only object',
    SDO_ABORT_NO_OBJECT: 'object does not exist in the object dictionary',
    SDO_ABORT_VALUE_RANGE: 'value range of parameter exceeded',
}


# --- CiA 402 device control ------------------------------------------------------------------


class DriveState(enum.Enum):
    """CiA 402 power drive states (CiA 402-2, figure 'state machine')."""

    NOT_READY_TO_SWITCH_ON = 'not ready to switch on'
    SWITCH_ON_DISABLED = 'switch on disabled'
    READY_TO_SWITCH_ON = 'ready to switch on'
    SWITCHED_ON = 'switched on'
    OPERATION_ENABLED = 'operation enabled'
    QUICK_STOP_ACTIVE = 'quick stop active'
    FAULT_REACTION_ACTIVE = 'fault reaction active'
    FAULT = 'fault'
    UNKNOWN = 'unknown'


class Controlword(enum.IntEnum):
    """Controlword values of the device-control commands (CiA 402-2 table 'commands')."""

    DISABLE_VOLTAGE = 0x0000
    QUICK_STOP = 0x0002
    SHUTDOWN = 0x0006
    SWITCH_ON = 0x0007            # also 'disable operation' from operation enabled
    ENABLE_OPERATION = 0x000F
    FAULT_RESET = 0x0080          # acts on the rising edge of bit 7


CW_FAULT_RESET_BIT = 0x0080

# Statusword bits (CiA 402-2 6041h).
SW_READY_TO_SWITCH_ON = 0x0001
SW_SWITCHED_ON = 0x0002
SW_OPERATION_ENABLED = 0x0004
SW_FAULT = 0x0008
SW_VOLTAGE_ENABLED = 0x0010
SW_QUICK_STOP = 0x0020            # 1 = quick stop NOT active
SW_SWITCH_ON_DISABLED = 0x0040
SW_WARNING = 0x0080
SW_REMOTE = 0x0200
SW_TARGET_REACHED = 0x0400

# (mask, value, state): the state patterns of the statusword (CiA 402-2 table 30).
_STATUS_PATTERNS = (
    (0x004F, 0x0000, DriveState.NOT_READY_TO_SWITCH_ON),
    (0x004F, 0x0040, DriveState.SWITCH_ON_DISABLED),
    (0x006F, 0x0021, DriveState.READY_TO_SWITCH_ON),
    (0x006F, 0x0023, DriveState.SWITCHED_ON),
    (0x006F, 0x0027, DriveState.OPERATION_ENABLED),
    (0x006F, 0x0007, DriveState.QUICK_STOP_ACTIVE),
    (0x004F, 0x000F, DriveState.FAULT_REACTION_ACTIVE),
    (0x004F, 0x0008, DriveState.FAULT),
)

_STATE_BITS = {
    DriveState.NOT_READY_TO_SWITCH_ON: 0x0000,
    DriveState.SWITCH_ON_DISABLED: 0x0040,
    DriveState.READY_TO_SWITCH_ON: 0x0021 | SW_VOLTAGE_ENABLED,
    DriveState.SWITCHED_ON: 0x0023 | SW_VOLTAGE_ENABLED,
    DriveState.OPERATION_ENABLED: 0x0027 | SW_VOLTAGE_ENABLED,
    DriveState.QUICK_STOP_ACTIVE: 0x0007 | SW_VOLTAGE_ENABLED,
    DriveState.FAULT_REACTION_ACTIVE: 0x000F,
    DriveState.FAULT: 0x0008,
}


def decode_statusword(statusword: int) -> DriveState:
    """Return the CiA 402 state encoded in ``statusword`` (UNKNOWN for no pattern)."""
    for mask, value, state in _STATUS_PATTERNS:
        if statusword & mask == value:
            return state
    return DriveState.UNKNOWN


def statusword_for(state: DriveState, target_reached: bool = False) -> int:
    """Return the statusword a drive reports in ``state`` (remote bit set)."""
    word = _STATE_BITS[state] | SW_REMOTE
    if target_reached:
        word |= SW_TARGET_REACHED
    return word


class Target(enum.Enum):
    """What the master wants a drive to be."""

    ENABLED = 'enabled'        # operation enabled: follows the target velocity
    DISABLED = 'disabled'      # ready to switch on: power stage off
    QUICK_STOP = 'quick stop'  # decelerate on the quick-stop ramp and hold


def controlword_toward(state: DriveState, target: Target) -> int:
    """Return the controlword that moves a drive in ``state`` one step toward ``target``.

    Fault is left alone (fault reset is an explicit master decision, see
    :data:`Controlword.FAULT_RESET`); unknown and transient states get 'disable voltage'
    except under quick stop, which is safe in every state.
    """
    if target is Target.QUICK_STOP:
        return Controlword.QUICK_STOP
    if state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
        return Controlword.DISABLE_VOLTAGE
    if target is Target.DISABLED:
        if state is DriveState.QUICK_STOP_ACTIVE:
            return Controlword.DISABLE_VOLTAGE           # transition 12
        return Controlword.SHUTDOWN                      # transitions 2, 6, 8
    # Target.ENABLED: walk 2 -> 3 -> 4 (CiA 402-2 figure 'state machine').
    if state is DriveState.SWITCH_ON_DISABLED:
        return Controlword.SHUTDOWN
    if state is DriveState.READY_TO_SWITCH_ON:
        return Controlword.SWITCH_ON
    if state in (DriveState.SWITCHED_ON, DriveState.OPERATION_ENABLED):
        return Controlword.ENABLE_OPERATION
    return Controlword.DISABLE_VOLTAGE                   # quick stop active, not ready, unknown


def apply_controlword(state: DriveState, controlword: int, previous_controlword: int,
                      fault_cleared: bool) -> DriveState:
    """Return the drive state after receiving ``controlword`` (drive side of CiA 402).

    Implements transitions 2-12 and 15-16 of the CiA 402 state machine for a drive whose
    quick-stop option code is 6 (stop on the quick-stop ramp and stay in quick stop active).
    ``fault_cleared`` tells whether the fault cause is gone (fault reset is refused otherwise).
    """
    rising_reset = bool(controlword & CW_FAULT_RESET_BIT) and not (
        previous_controlword & CW_FAULT_RESET_BIT)
    if state is DriveState.FAULT:
        return DriveState.SWITCH_ON_DISABLED if rising_reset and fault_cleared else state
    if state in (DriveState.FAULT_REACTION_ACTIVE, DriveState.NOT_READY_TO_SWITCH_ON):
        return state
    if controlword & CW_FAULT_RESET_BIT:
        return state                                     # reset bit outside fault: no command
    low = controlword & 0x000F
    disable_voltage = not (low & 0x0002)
    quick_stop = (low & 0x0006) == 0x0002
    shutdown = (low & 0x0007) == 0x0006
    switch_on = low == 0x0007
    enable = low == 0x000F
    if state is DriveState.SWITCH_ON_DISABLED:
        return DriveState.READY_TO_SWITCH_ON if shutdown else state          # 2
    if state is DriveState.READY_TO_SWITCH_ON:
        if disable_voltage or quick_stop:
            return DriveState.SWITCH_ON_DISABLED                              # 7
        if switch_on or enable:
            return DriveState.SWITCHED_ON                                     # 3
        return state
    if state is DriveState.SWITCHED_ON:
        if disable_voltage or quick_stop:
            return DriveState.SWITCH_ON_DISABLED                              # 10
        if shutdown:
            return DriveState.READY_TO_SWITCH_ON                              # 6
        return DriveState.OPERATION_ENABLED if enable else state              # 4
    if state is DriveState.OPERATION_ENABLED:
        if disable_voltage:
            return DriveState.SWITCH_ON_DISABLED                              # 9
        if quick_stop:
            return DriveState.QUICK_STOP_ACTIVE                               # 11
        if shutdown:
            return DriveState.READY_TO_SWITCH_ON                              # 8
        return DriveState.SWITCHED_ON if switch_on else state                 # 5
    if state is DriveState.QUICK_STOP_ACTIVE:
        if disable_voltage:
            return DriveState.SWITCH_ON_DISABLED                              # 12
        return DriveState.OPERATION_ENABLED if enable else state              # 16
    return state


# --- EMCY error codes (CiA 301 table 21 and CiA 402-2 annex) ------------------------------
EMCY_TEXT = {
    0x0000: 'error reset or no error',
    0x1000: 'generic error',
    0x2310: 'continuous over-current',
    0x3210: 'DC link over-voltage',
    0x3220: 'DC link under-voltage',
    0x4210: 'excess temperature device',
    0x5530: 'EEPROM fault',
    0x7305: 'incremental sensor 1 fault',
    0x8110: 'CAN overrun (objects lost)',
    0x8120: 'CAN in error passive mode',
    0x8130: 'life guard error or heartbeat error',
    0x8140: 'recovered from bus off',
    0x8250: 'RPDO timeout',
    0x8611: 'following error',
    0xFF00: 'manufacturer-specific error',
}
EMCY_CLASS_TEXT = {
    0x1000: 'generic error', 0x2000: 'current error', 0x3000: 'voltage error',
    0x4000: 'temperature error', 0x5000: 'device hardware error',
    0x6000: 'device software error', 0x7000: 'additional modules error',
    0x8000: 'monitoring error', 0x9000: 'external error', 0xF000: 'additional functions error',
}


def emcy_text(code: int) -> str:
    """Return a readable name of an EMCY error code (falls back to its class)."""
    if code in EMCY_TEXT:
        return EMCY_TEXT[code]
    generic = (EMCY_TEXT.get(code & 0xFF00) or EMCY_CLASS_TEXT.get(code & 0xF000)
               if code & 0xFF00 else None)
    if generic is not None:
        return f'{generic} (0x{code:04X})'
    return f'error code 0x{code:04X}'

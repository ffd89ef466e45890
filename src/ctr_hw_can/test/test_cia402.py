import pytest

from ctr_hw_can import cia402 as co
from ctr_hw_can.cia402 import Controlword as CW
from ctr_hw_can.cia402 import DriveState as S


@pytest.mark.parametrize('word, state', [
    (0x0000, S.NOT_READY_TO_SWITCH_ON),
    (0x0250, S.SWITCH_ON_DISABLED),        # remote + voltage bits do not matter
    (0x0231, S.READY_TO_SWITCH_ON),
    (0x0233, S.SWITCHED_ON),
    (0x0637, S.OPERATION_ENABLED),         # target reached set
    (0x0217, S.QUICK_STOP_ACTIVE),
    (0x001F, S.FAULT_REACTION_ACTIVE),
    (0x0208, S.FAULT),
    (0x0029, S.UNKNOWN),                   # fault bit with ready bit: no pattern
])
def test_decode_statusword_patterns(word, state):
    assert co.decode_statusword(word) is state


@pytest.mark.parametrize('state', [s for s in S if s is not S.UNKNOWN])
def test_statusword_for_round_trips(state):
    assert co.decode_statusword(co.statusword_for(state)) is state


def walk(state, target, steps=6):
    previous = 0
    visited = [state]
    for _ in range(steps):
        word = co.controlword_toward(state, target)
        state = co.apply_controlword(state, word, previous, fault_cleared=True)
        previous = word
        visited.append(state)
    return visited


def test_enable_walk_follows_transitions_2_3_4():
    visited = walk(S.SWITCH_ON_DISABLED, co.Target.ENABLED)
    assert visited[:4] == [S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, S.SWITCHED_ON,
                           S.OPERATION_ENABLED]
    assert visited[-1] is S.OPERATION_ENABLED


def test_disable_from_enabled_goes_to_ready_and_quick_stop_holds():
    assert walk(S.OPERATION_ENABLED, co.Target.DISABLED)[1] is S.READY_TO_SWITCH_ON
    assert walk(S.OPERATION_ENABLED, co.Target.QUICK_STOP)[1:] == [S.QUICK_STOP_ACTIVE] * 6
    # from quick stop active, 'disabled' needs disable voltage (12) then shutdown (2)
    assert walk(S.QUICK_STOP_ACTIVE, co.Target.DISABLED)[1:3] == [
        S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON]
    # and re-enabling from quick stop goes through switch on disabled, not transition 16
    assert walk(S.QUICK_STOP_ACTIVE, co.Target.ENABLED)[-1] is S.OPERATION_ENABLED


def test_quick_stop_from_lower_states_disables_voltage():
    assert co.apply_controlword(S.READY_TO_SWITCH_ON, CW.QUICK_STOP, 0, True) is \
        S.SWITCH_ON_DISABLED
    assert co.apply_controlword(S.SWITCHED_ON, CW.QUICK_STOP, 0, True) is S.SWITCH_ON_DISABLED


def test_fault_reset_needs_rising_edge_and_cleared_cause():
    assert co.apply_controlword(S.FAULT, CW.FAULT_RESET, 0, True) is S.SWITCH_ON_DISABLED
    assert co.apply_controlword(S.FAULT, CW.FAULT_RESET, CW.FAULT_RESET, True) is S.FAULT
    assert co.apply_controlword(S.FAULT, CW.FAULT_RESET, 0, False) is S.FAULT
    assert co.apply_controlword(S.FAULT, CW.ENABLE_OPERATION, 0, True) is S.FAULT
    # the master never walks a faulted drive anywhere by itself
    assert co.controlword_toward(S.FAULT, co.Target.ENABLED) == CW.DISABLE_VOLTAGE


def test_emcy_text():
    assert co.emcy_text(0x2310) == 'continuous over-current'
    assert 'generic' not in co.emcy_text(0x8611)
    assert co.emcy_text(0x2311).endswith('(0x2311)')
    assert co.emcy_text(0x0001) == 'error code 0x0001'

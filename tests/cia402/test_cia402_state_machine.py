"""The CiA 402 state machine against the standard's tables (CiA 402-2 / IEC 61800-7-201:2015,
6.3: the figure "state machine" with transitions 0-16, the table "device control commands"
(controlword bits 7, 3, 2, 1, 0) and the table "state coding" (statusword bits 6, 5, 3, 2, 1,
0)). The rows below are typed from those tables, not from drivers/cia402.py."""

from __future__ import annotations

import pytest

from enps_drivers.cia402 import State, command_of, controlword_for, state_of, statusword_of, transition

S = State
# device control commands: controlword -> command (x bits set to 0 and to 1 where free)
COMMANDS = [
    (0b0000_0110, "shutdown"), (0b0111_1110 & 0x7E, "shutdown"),       # 0xxx x110
    (0b0000_0111, "switch on"),                                          # 0xxx 0111
    (0b0000_0000, "disable voltage"), (0b0000_1101, "disable voltage"),  # 0xxx xx0x
    (0b0000_0010, "quick stop"), (0b0000_1011, "quick stop"),            # 0xxx x01x
    (0b0000_1111, "enable operation"),                                   # 0xxx 1111
]

# state coding: statusword (bit 9 remote and the free bits set both ways) -> state
STATUS = [
    (0x0000, S.NOT_READY_TO_SWITCH_ON), (0x0020, S.NOT_READY_TO_SWITCH_ON),   # x0xx 0000
    (0x0040, S.SWITCH_ON_DISABLED), (0x0260, S.SWITCH_ON_DISABLED),           # x1xx 0000
    (0x0021, S.READY_TO_SWITCH_ON), (0x0231, S.READY_TO_SWITCH_ON),           # x01x 0001
    (0x0023, S.SWITCHED_ON), (0x0233, S.SWITCHED_ON),                         # x01x 0011
    (0x0027, S.OPERATION_ENABLED), (0x0237, S.OPERATION_ENABLED),             # x01x 0111
    (0x0007, S.QUICK_STOP_ACTIVE), (0x0217, S.QUICK_STOP_ACTIVE),             # x00x 0111
    (0x000F, S.FAULT_REACTION_ACTIVE), (0x023F, S.FAULT_REACTION_ACTIVE),     # x0xx 1111
    (0x0008, S.FAULT), (0x0238, S.FAULT),                                     # x0xx 1000
]

SHUTDOWN, SWITCH_ON, DISABLE_VOLTAGE, QUICK_STOP = 0x06, 0x07, 0x00, 0x02
DISABLE_OPERATION, ENABLE_OPERATION, FAULT_RESET = 0x07, 0x0F, 0x80
# transitions of the figure: (number, from, controlword, to)
TRANSITIONS = [
    (1, S.NOT_READY_TO_SWITCH_ON, 0x00, S.SWITCH_ON_DISABLED),   # automatic after init
    (2, S.SWITCH_ON_DISABLED, SHUTDOWN, S.READY_TO_SWITCH_ON),
    (3, S.READY_TO_SWITCH_ON, SWITCH_ON, S.SWITCHED_ON),
    (4, S.SWITCHED_ON, ENABLE_OPERATION, S.OPERATION_ENABLED),
    (5, S.OPERATION_ENABLED, DISABLE_OPERATION, S.SWITCHED_ON),
    (6, S.SWITCHED_ON, SHUTDOWN, S.READY_TO_SWITCH_ON),
    (7, S.READY_TO_SWITCH_ON, QUICK_STOP, S.SWITCH_ON_DISABLED),
    (7, S.READY_TO_SWITCH_ON, DISABLE_VOLTAGE, S.SWITCH_ON_DISABLED),
    (8, S.OPERATION_ENABLED, SHUTDOWN, S.READY_TO_SWITCH_ON),
    (9, S.OPERATION_ENABLED, DISABLE_VOLTAGE, S.SWITCH_ON_DISABLED),
    (10, S.SWITCHED_ON, DISABLE_VOLTAGE, S.SWITCH_ON_DISABLED),
    (10, S.SWITCHED_ON, QUICK_STOP, S.SWITCH_ON_DISABLED),
    (11, S.OPERATION_ENABLED, QUICK_STOP, S.QUICK_STOP_ACTIVE),
    (12, S.QUICK_STOP_ACTIVE, DISABLE_VOLTAGE, S.SWITCH_ON_DISABLED),
    (15, S.FAULT, FAULT_RESET, S.SWITCH_ON_DISABLED),            # rising edge of bit 7
    (16, S.QUICK_STOP_ACTIVE, ENABLE_OPERATION, S.OPERATION_ENABLED),
]
NOT_A_TRANSITION = [   # commands the figure has no arrow for: the state stays
    (S.SWITCH_ON_DISABLED, SWITCH_ON), (S.SWITCH_ON_DISABLED, ENABLE_OPERATION),
    (S.OPERATION_ENABLED, ENABLE_OPERATION), (S.FAULT, SHUTDOWN), (S.FAULT, ENABLE_OPERATION),
    (S.QUICK_STOP_ACTIVE, QUICK_STOP),
]


@pytest.mark.parametrize("controlword, command", COMMANDS)
def test_controlword_commands(controlword, command):
    assert command_of(controlword) == command


@pytest.mark.parametrize("statusword, state", STATUS)
def test_statusword_states(statusword, state):
    assert state_of(statusword) is state


@pytest.mark.parametrize("state", list(State))
def test_the_node_reports_the_state_it_is_in(state):
    assert state_of(statusword_of(state)) is state


@pytest.mark.parametrize("number, start, controlword, end", TRANSITIONS)
def test_transitions_of_the_standard(number, start, controlword, end):
    assert transition(start, controlword, previous=0) is end, f"transition {number}"


@pytest.mark.parametrize("start, controlword", NOT_A_TRANSITION)
def test_no_arrow_no_change(start, controlword):
    assert transition(start, controlword, previous=0) is start


@pytest.mark.parametrize("start", [s for s in State if s not in (S.FAULT_REACTION_ACTIVE, S.FAULT)])
def test_a_fault_in_any_state_starts_the_fault_reaction(start):
    assert transition(start, ENABLE_OPERATION, 0, fault=True) is S.FAULT_REACTION_ACTIVE  # 13
    assert transition(S.FAULT_REACTION_ACTIVE, ENABLE_OPERATION, 0, fault=True) is S.FAULT  # 14


def test_fault_reset_needs_a_rising_edge_and_the_cause_gone():
    assert transition(S.FAULT, FAULT_RESET, previous=FAULT_RESET) is S.FAULT     # no edge
    assert transition(S.FAULT, FAULT_RESET, previous=0, fault=True) is S.FAULT   # cause still there


def test_the_host_walks_the_node_up_and_down_one_transition_per_sync():
    """The master's controlwords take the node 2, 3, 4 up and 5, 6 down (the figure's path),
    and out of a fault by 15."""
    def walk(state, enable, n):
        cw, seen = 0, [state]
        for _ in range(n):
            cw_next = controlword_for(state, enable, cw)
            state, cw = transition(state, cw_next, cw), cw_next
            seen.append(state)
        return seen
    assert walk(S.SWITCH_ON_DISABLED, True, 3) == [
        S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, S.SWITCHED_ON, S.OPERATION_ENABLED]
    assert walk(S.OPERATION_ENABLED, False, 2) == [
        S.OPERATION_ENABLED, S.SWITCHED_ON, S.READY_TO_SWITCH_ON]
    assert walk(S.FAULT, False, 2)[-1] is S.READY_TO_SWITCH_ON      # 15, then 2
    assert walk(S.FAULT, True, 4)[-1] is S.FAULT     # no fault reset while torque is asked

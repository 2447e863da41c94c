"""The CiA 402 state machine (canopen/cia402.py): statusword decoding, the master's path to
operation enabled, the drive's transitions, the fault reset's edge, quick stop."""
import pytest

from exo_rmrctc.canopen.cia402 import Command
from exo_rmrctc.canopen.cia402 import command_of
from exo_rmrctc.canopen.cia402 import Drive
from exo_rmrctc.canopen.cia402 import next_controlword
from exo_rmrctc.canopen.cia402 import State
from exo_rmrctc.canopen.cia402 import state_of
from exo_rmrctc.canopen.cia402 import Target


@pytest.mark.parametrize('statusword, state', [
    (0x0000, State.NOT_READY_TO_SWITCH_ON), (0x0250, State.SWITCH_ON_DISABLED),
    (0x0231, State.READY_TO_SWITCH_ON), (0x0233, State.SWITCHED_ON),
    (0x0237, State.OPERATION_ENABLED), (0x0217, State.QUICK_STOP_ACTIVE),
    (0x021F, State.FAULT_REACTION_ACTIVE), (0x0218, State.FAULT),
    (0x1637, State.OPERATION_ENABLED)])             # other bits (warning, target reached)
def test_statusword_decodes_to_the_standards_states(statusword, state):
    assert state_of(statusword) is state


def test_a_statusword_of_no_state_is_refused():
    with pytest.raises(ValueError, match='statusword must'):
        state_of(0x0005)


@pytest.mark.parametrize('controlword, command', [
    (0x06, Command.SHUTDOWN), (0x07, Command.SWITCH_ON), (0x0F, Command.ENABLE_OPERATION),
    (0x00, Command.DISABLE_VOLTAGE), (0x02, Command.QUICK_STOP), (0x0B, Command.QUICK_STOP),
    (0x80, Command.FAULT_RESET)])
def test_controlword_decodes_as_a_drive_does(controlword, command):
    assert command_of(controlword) is command


def test_the_drive_states_every_statusword_it_reports():
    drive = Drive()
    seen = []
    for controlword in (0x06, 0x07, 0x0F):
        seen.append(drive.on_controlword(controlword))
        assert state_of(drive.statusword()) is drive.state
    assert seen == [State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED]
    assert drive.torque_enabled


def test_the_master_brings_a_drive_to_operation_enabled_and_holds_it_switched_on():
    drive, controlword = Drive(), 0
    path = []
    for _ in range(5):
        controlword = next_controlword(drive.state, Target.ENABLED, previous=controlword)
        path.append(drive.on_controlword(controlword))
    assert path[:3] == [State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED]
    assert path[3:] == [State.OPERATION_ENABLED] * 2        # and stays
    controlword = next_controlword(drive.state, Target.HELD, previous=controlword)
    assert drive.on_controlword(controlword) is State.SWITCHED_ON      # 5: no torque


def test_a_fault_is_reset_only_on_a_rising_edge_and_once_its_cause_is_gone():
    drive = Drive()
    for controlword in (0x06, 0x07, 0x0F):
        drive.on_controlword(controlword)
    drive.fault()
    assert drive.state is State.FAULT and not drive.torque_enabled
    # without a reset asked, the master keeps the drive's voltage off
    assert next_controlword(State.FAULT, Target.ENABLED) == 0x00
    assert drive.on_controlword(0x80, fault_present=True) is State.FAULT     # cause still there
    assert drive.on_controlword(0x80) is State.FAULT                       # no edge: held high
    controlword = next_controlword(State.FAULT, Target.ENABLED, reset=True, previous=0x80)
    assert controlword == 0x00                                             # low first
    drive.on_controlword(controlword)
    controlword = next_controlword(State.FAULT, Target.ENABLED, reset=True, previous=0x00)
    assert drive.on_controlword(controlword) is State.SWITCH_ON_DISABLED    # 15
    for _ in range(3):
        controlword = next_controlword(drive.state, Target.ENABLED, reset=True,
                                       previous=controlword)
        drive.on_controlword(controlword)
    assert drive.state is State.OPERATION_ENABLED and drive.faults == 1


def test_quick_stop_holds_until_disable_voltage_then_climbs_again():
    drive = Drive()
    for controlword in (0x06, 0x07, 0x0F):
        drive.on_controlword(controlword)
    assert drive.on_controlword(Command.QUICK_STOP.value) is State.QUICK_STOP_ACTIVE  # 11
    assert not drive.torque_enabled
    assert next_controlword(State.QUICK_STOP_ACTIVE, Target.ENABLED) == 0x00
    assert drive.on_controlword(0x00) is State.SWITCH_ON_DISABLED                      # 12

"""The CiA 402 power drive state machine (IEC 61800-7-201, 'Drive states'), both sides.

The master (the driver) reads a drive's statusword 0x6041 and writes its controlword 0x6040;
the drive (the emulator) takes the controlword and answers with the statusword. States,
statusword masks and controlword commands are the standard's; the transitions are numbered
as there (0 to 16). Modes of operation 0x6060: cyclic synchronous torque is 10.
"""
import enum

__all__ = ['State', 'state_of', 'Command', 'command_of', 'next_controlword', 'Drive',
           'CST_MODE', 'FAULT_RESET_BIT', 'Target']

CST_MODE = 10               # 0x6060 / 0x6061: cyclic synchronous torque
FAULT_RESET_BIT = 0x80      # controlword bit 7: a rising edge resets a fault (transition 15)
_QUICK_STOP_BIT = 0x20      # statusword bit 5, low while a quick stop is active
_VOLTAGE_BIT = 0x10         # statusword bit 4
_REMOTE_BIT = 0x200         # statusword bit 9: the drive follows the controlword


class State(enum.Enum):
    """The drive states, with the statusword's (mask, value) of each."""

    NOT_READY_TO_SWITCH_ON = (0x4F, 0x00)
    SWITCH_ON_DISABLED = (0x4F, 0x40)
    READY_TO_SWITCH_ON = (0x6F, 0x21)
    SWITCHED_ON = (0x6F, 0x23)
    OPERATION_ENABLED = (0x6F, 0x27)
    QUICK_STOP_ACTIVE = (0x6F, 0x07)
    FAULT_REACTION_ACTIVE = (0x4F, 0x0F)
    FAULT = (0x4F, 0x08)

    @property
    def label(self):
        return self.name.lower().replace('_', ' ')


def state_of(statusword):
    """The State a statusword 0x6041 reports; ValueError for a pattern the standard has not."""
    for state in State:
        mask, value = state.value
        if statusword & mask == value:
            return state
    raise ValueError(f'statusword must encode a CiA 402 state (statusword: 0x{statusword:04X})')


class Command(enum.Enum):
    """The controlword commands, as the value of bits 0-3 and 7 a master sends."""

    SHUTDOWN = 0x06
    SWITCH_ON = 0x07            # also 'disable operation' from operation enabled
    ENABLE_OPERATION = 0x0F
    DISABLE_VOLTAGE = 0x00
    QUICK_STOP = 0x02
    FAULT_RESET = FAULT_RESET_BIT


def command_of(controlword, previous=0):
    """The Command a controlword 0x6040 asks for, as a drive decodes it (the fault reset on
    the rising edge of bit 7 only: previous is the last controlword taken)."""
    if controlword & FAULT_RESET_BIT and not previous & FAULT_RESET_BIT:
        return Command.FAULT_RESET
    if not controlword & 0x02:
        return Command.DISABLE_VOLTAGE
    if not controlword & 0x04:
        return Command.QUICK_STOP
    if not controlword & 0x01:
        return Command.SHUTDOWN
    if not controlword & 0x08:
        return Command.SWITCH_ON
    return Command.ENABLE_OPERATION


class Target(enum.Enum):
    """Where a master drives a drive's state to."""

    DISABLED = 'disabled'            # switch on disabled: no power stage
    HELD = 'held'                    # switched on: powered, no torque (its brake holds)
    ENABLED = 'enabled'              # operation enabled: the target torque acts


def next_controlword(state, target, reset=False, previous=0):
    """The controlword that moves a drive in `state` one transition towards `target`
    (Target); a drive in fault is reset only when `reset` (a rising edge of bit 7: a
    controlword with bit 7 low is sent first if the previous one had it set)."""
    if state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
        if reset and state is State.FAULT and not previous & FAULT_RESET_BIT:
            return Command.FAULT_RESET.value
        return Command.DISABLE_VOLTAGE.value
    if state is State.NOT_READY_TO_SWITCH_ON or target is Target.DISABLED:
        return Command.DISABLE_VOLTAGE.value
    if state is State.QUICK_STOP_ACTIVE:
        return Command.DISABLE_VOLTAGE.value            # 12, then up again from 2
    if state is State.SWITCH_ON_DISABLED:
        return Command.SHUTDOWN.value                    # 2
    if state is State.READY_TO_SWITCH_ON:
        return Command.SWITCH_ON.value                   # 3
    if target is Target.HELD:
        return Command.SWITCH_ON.value                   # stays switched on, or 5
    return Command.ENABLE_OPERATION.value                # 4, or stays enabled


# the drive side: (state, command) -> next state, by transition number
_TRANSITIONS = {
    (State.SWITCH_ON_DISABLED, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,          # 2
    (State.READY_TO_SWITCH_ON, Command.SWITCH_ON): State.SWITCHED_ON,                # 3
    (State.SWITCHED_ON, Command.ENABLE_OPERATION): State.OPERATION_ENABLED,          # 4
    (State.OPERATION_ENABLED, Command.SWITCH_ON): State.SWITCHED_ON,                 # 5
    (State.SWITCHED_ON, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,                 # 6
    (State.READY_TO_SWITCH_ON, Command.QUICK_STOP): State.SWITCH_ON_DISABLED,        # 7
    (State.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,   # 7
    (State.OPERATION_ENABLED, Command.SHUTDOWN): State.READY_TO_SWITCH_ON,           # 8
    (State.OPERATION_ENABLED, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,    # 9
    (State.SWITCHED_ON, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,          # 10
    (State.SWITCHED_ON, Command.QUICK_STOP): State.SWITCH_ON_DISABLED,               # 10
    (State.OPERATION_ENABLED, Command.QUICK_STOP): State.QUICK_STOP_ACTIVE,          # 11
    (State.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE): State.SWITCH_ON_DISABLED,    # 12
    (State.FAULT, Command.FAULT_RESET): State.SWITCH_ON_DISABLED,                    # 15
}


class Drive:
    """The state machine of one drive, as the drive runs it.

    It starts in switch on disabled (transitions 0 and 1 are the drive's own, at power-up).
    on_controlword(cw, fault_present) takes each controlword; fault() is transitions 13 and
    14 at once (the emulated fault reaction, the dynamic brake, takes no time). A fault reset
    is refused while fault_present (the cause is still there): the drive stays in fault.
    A quick stop stays active until disable voltage (transition 12): the quick stop option
    code 0x605A of 5 to 8, whose reaction here is the dynamic brake.
    """

    def __init__(self):
        self.state = State.SWITCH_ON_DISABLED
        self.previous = 0
        self.faults = 0

    @property
    def torque_enabled(self):
        return self.state is State.OPERATION_ENABLED

    def on_controlword(self, controlword, fault_present=False):
        """Take a controlword; returns the state after it."""
        command = command_of(controlword, self.previous)
        self.previous = controlword
        if command is Command.FAULT_RESET and fault_present:
            return self.state
        self.state = _TRANSITIONS.get((self.state, command), self.state)
        return self.state

    def fault(self):
        """A fault: transitions 13 and 14 (from any state)."""
        if self.state is not State.FAULT:
            self.faults += 1
        self.state = State.FAULT

    def statusword(self):
        """The statusword 0x6041 of the state: its pattern, voltage enabled once powered,
        remote (bit 9) always."""
        value = self.state.value[1] | _REMOTE_BIT
        if self.state in (State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE,
                          State.FAULT_REACTION_ACTIVE):
            value |= _VOLTAGE_BIT
        if self.state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON,
                          State.OPERATION_ENABLED):
            value |= _QUICK_STOP_BIT
        return value

"""EMCY messages (CiA 301, 'Emergency object'): the error code and register, in words.

The codes are CiA 301's classes and the CiA 402 (IEC 61800-7-201, 'Error code') ones a torque
drive sends; a manufacturer's own codes fall back to their class (upstream canopen's
EmcyError.DESCRIPTIONS has the same classes).
"""
__all__ = ['EMCY_CODES', 'describe_emcy', 'REGISTER_BITS', 'OVER_CURRENT', 'FOLLOWING_ERROR',
           'HEARTBEAT_ERROR']

OVER_CURRENT = 0x2310           # continuous over-current (output side)
FOLLOWING_ERROR = 0x8611        # position control: following error
HEARTBEAT_ERROR = 0x8130        # life guard error or heartbeat error
EMCY_CODES = {
    0x0000: 'error reset or no error',
    0x2310: 'continuous over-current',
    0x2320: 'short circuit or earth leakage',
    0x3210: 'DC link over-voltage',
    0x3220: 'DC link under-voltage',
    0x4310: 'drive temperature too high',
    0x5530: 'data storage error',
    0x7121: 'motor blocked',
    0x7305: 'incremental sensor 1 fault',
    0x8110: 'CAN overrun (objects lost)',
    0x8130: 'life guard error or heartbeat error',
    0x8140: 'recovered from bus off',
    0x8611: 'following error',
    0xFF00: 'device specific',
}
# the classes, for codes not listed above (the first digit, CiA 301 table 'Emergency error codes')
_CLASSES = {0x1: 'generic error', 0x2: 'current', 0x3: 'voltage', 0x4: 'temperature',
            0x5: 'device hardware', 0x6: 'device software', 0x7: 'additional modules',
            0x8: 'monitoring', 0x9: 'external error', 0xF: 'additional functions'}
# the error register's bits (0x1001)
REGISTER_BITS = ('generic', 'current', 'voltage', 'temperature', 'communication',
                 'device profile specific', 'reserved', 'manufacturer specific')


def describe_emcy(code, register):
    """'0x2310 continuous over-current (register 0x03: generic, current)'."""
    text = EMCY_CODES.get(code) or _CLASSES.get(code >> 12, 'unknown')
    bits = [name for i, name in enumerate(REGISTER_BITS) if register >> i & 1]
    return (f'0x{code:04X} {text} (register 0x{register:02X}'
            + (f': {", ".join(bits)})' if bits else ')'))

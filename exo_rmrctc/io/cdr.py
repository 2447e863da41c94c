"""CDR (XCDR1, little endian) for the message types of the topic contract.

The offline simulator writes its bags with this module, and the nodes' 1 kHz path takes and
publishes serialized bytes through it, so that no Python message object is built per message
(a JointState object costs about ten times its bytes to build and publish). test/io/test_cdr.py
checks the bytes against ``rclpy.serialization`` field for field. Alignment is relative to the
end of the 4-byte encapsulation header, as in Fast CDR.

The hot-path forms, whose message layout is fixed at construction, are cdr_fixed.py; a
message in any other layout comes here, to the general decoders.
"""
import struct

import numpy as np

__all__ = ['encode_joint_state', 'decode_joint_state', 'encode_float64_multi_array',
           'decode_float64_multi_array', 'encode_clock', 'decode_clock', 'MALFORMED',
           'JOINT_STATE', 'FLOAT64_MULTI_ARRAY', 'STRING', 'TF_MESSAGE', 'encode_string',
           'decode_string', 'encode_tf_message', 'decode_tf_message', 'DIAGNOSTIC_ARRAY',
           'encode_diagnostic_array', 'decode_diagnostic_array', 'Writer', 'array_layout',
           'STAMP']

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64_MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'
STRING = 'std_msgs/msg/String'
TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
_HEADER = b'\x00\x01\x00\x00'


class Writer:
    """A message's bytes as they are appended, and where the alignment padding went (the
    templates of cdr_fixed.py leave it out of their comparison)."""

    def __init__(self):
        self.buf = bytearray(_HEADER)
        self.padding = []            # byte positions that are alignment padding

    def align(self, n):
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.padding.extend(range(len(self.buf), len(self.buf) + pad))
            self.buf += b'\x00' * pad

    def u8(self, v):
        self.buf += struct.pack('<B', v)

    def u32(self, v):
        self.align(4)
        self.buf += struct.pack('<I', v)

    def i32(self, v):
        self.align(4)
        self.buf += struct.pack('<i', v)

    def string(self, s):
        data = s.encode('utf-8')
        self.u32(len(data) + 1)
        self.buf += data + b'\x00'

    def strings(self, items):
        self.u32(len(items))
        for s in items:
            self.string(s)

    def doubles(self, values):
        """Append a sequence of doubles; returns the offset of its first value."""
        arr = np.ascontiguousarray(values, dtype='<f8')
        self.u32(arr.size)
        if arr.size:
            self.align(8)
        start = len(self.buf)
        self.buf += arr.tobytes()
        return start


class _Reader:
    def __init__(self, data):
        if bytes(data[:2]) != b'\x00\x01':
            raise ValueError(f'not little-endian CDR (header: {bytes(data[:4])!r})')
        self.data = memoryview(data)
        self.pos = 4

    def align(self, n):
        self.pos += (-(self.pos - 4)) % n

    def u8(self):
        v = struct.unpack_from('<B', self.data, self.pos)[0]
        self.pos += 1
        return v

    def u32(self):
        self.align(4)
        v = struct.unpack_from('<I', self.data, self.pos)[0]
        self.pos += 4
        return v

    def i32(self):
        self.align(4)
        v = struct.unpack_from('<i', self.data, self.pos)[0]
        self.pos += 4
        return v

    def string(self):
        n = self.u32()
        raw = bytes(self.data[self.pos:self.pos + n])
        self.pos += n
        if n == 0 or raw[-1:] != b'\x00':
            raise ValueError('CDR string without terminating NUL')
        return raw[:-1].decode('utf-8')

    def strings(self):
        return [self.string() for _ in range(self.u32())]

    def doubles(self):
        n = self.u32()
        if n == 0:
            return np.zeros(0)
        self.align(8)
        end = self.pos + 8 * n
        if end > len(self.data):
            raise ValueError(f'CDR sequence of {n} doubles runs past the message end')
        arr = np.frombuffer(self.data[self.pos:end], dtype='<f8').copy()
        self.pos = end
        return arr


def encode_joint_state(stamp_ns, names, position, velocity, effort, frame_id=''):
    """CDR bytes of a sensor_msgs/JointState stamped at stamp_ns (int, ns)."""
    w = Writer()
    w.i32(int(stamp_ns // 1_000_000_000))
    w.u32(int(stamp_ns % 1_000_000_000))
    w.string(frame_id)
    w.strings(list(names))
    w.doubles(position)
    w.doubles(velocity)
    w.doubles(effort)
    return bytes(w.buf)


def decode_joint_state(data, with_frame_id=False):
    """(stamp_ns, names, position, velocity, effort) from CDR bytes; with_frame_id, the
    header's frame_id follows the stamp."""
    r = _Reader(data)
    sec = r.i32()
    nsec = r.u32()
    frame_id = r.string()
    names = r.strings()
    stamp = sec * 1_000_000_000 + nsec
    if with_frame_id:
        return stamp, frame_id, names, r.doubles(), r.doubles(), r.doubles()
    return stamp, names, r.doubles(), r.doubles(), r.doubles()


def array_layout(dims, data_offset):
    """A writer holding a Float64MultiArray's layout, ready for its data."""
    w = Writer()
    w.u32(len(dims))
    for label, size, stride in dims:
        w.string(label)
        w.u32(int(size))
        w.u32(int(stride))
    w.u32(int(data_offset))
    return w


def encode_float64_multi_array(data, dims=(), data_offset=0):
    """CDR bytes of a std_msgs/Float64MultiArray; dims: [(label, size, stride), ...]."""
    w = array_layout(dims, data_offset)
    w.doubles(data)
    return bytes(w.buf)


def decode_float64_multi_array(data):
    """(dims [(label, size, stride)], data_offset, data) from CDR bytes."""
    r = _Reader(data)
    dims = [(r.string(), r.u32(), r.u32()) for _ in range(r.u32())]
    offset = r.u32()
    return dims, offset, r.doubles()


def encode_string(text):
    """CDR bytes of a std_msgs/String."""
    w = Writer()
    w.string(text)
    return bytes(w.buf)


def decode_string(data):
    return _Reader(data).string()


def encode_tf_message(transforms):
    """CDR bytes of a tf2_msgs/TFMessage: transforms is a sequence of (stamp_ns, frame_id,
    child_frame_id, translation (3,) m, rotation (4,) quaternion x, y, z, w)."""
    w = Writer()
    w.u32(len(transforms))
    for stamp_ns, frame_id, child, translation, rotation in transforms:
        w.i32(int(stamp_ns // 1_000_000_000))
        w.u32(int(stamp_ns % 1_000_000_000))
        w.string(frame_id)
        w.string(child)
        w.align(8)
        w.buf += np.concatenate((translation, rotation)).astype('<f8').tobytes()
    return bytes(w.buf)


def decode_tf_message(data):
    """The transforms of a tf2_msgs/TFMessage, as encode_tf_message takes them."""
    r = _Reader(data)
    out = []
    for _ in range(r.u32()):
        sec = r.i32()
        nsec = r.u32()
        frame_id = r.string()
        child = r.string()
        r.align(8)
        end = r.pos + 56
        if end > len(r.data):
            raise ValueError('CDR TransformStamped runs past the message end')
        values = np.frombuffer(r.data[r.pos:end], dtype='<f8').copy()
        r.pos = end
        out.append((sec * 1_000_000_000 + nsec, frame_id, child, values[:3], values[3:]))
    return out


def encode_diagnostic_array(stamp_ns, statuses):
    """CDR bytes of a diagnostic_msgs/DiagnosticArray: statuses is a sequence of (level,
    name, message, hardware_id, [(key, value), ...])."""
    w = Writer()
    w.i32(int(stamp_ns // 1_000_000_000))
    w.u32(int(stamp_ns % 1_000_000_000))
    w.string('')
    w.u32(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        w.u8(int(level))
        for text in (name, message, hardware_id):
            w.string(text)
        w.u32(len(values))
        for key, value in values:
            w.string(key)
            w.string(value)
    return bytes(w.buf)


def decode_diagnostic_array(data):
    """(stamp_ns, statuses) of a diagnostic_msgs/DiagnosticArray, as encode_diagnostic_array
    takes them: what a report needs of /diagnostics without rclpy."""
    r = _Reader(data)
    sec = r.i32()
    nsec = r.u32()
    r.string()                                   # frame_id
    statuses = []
    for _ in range(r.u32()):
        level = r.u8()
        name, message, hardware_id = r.string(), r.string(), r.string()
        values = [(r.string(), r.string()) for _ in range(r.u32())]
        statuses.append((level, name, message, hardware_id, values))
    return sec * 1_000_000_000 + nsec, statuses


STAMP = struct.Struct('<iI')
# what the decoders raise on bytes that are not the message they expect
MALFORMED = (ValueError, IndexError, struct.error, UnicodeDecodeError)


def encode_clock(t_ns):
    """CDR bytes of a rosgraph_msgs/Clock at t_ns (int, ns)."""
    return _HEADER + STAMP.pack(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def decode_clock(data):
    """t_ns of a rosgraph_msgs/Clock from CDR bytes; also the header stamp of any message
    that starts with a std_msgs/Header (JointState, TFMessage's first transform aside)."""
    if len(data) < 12 or bytes(data[:2]) != b'\x00\x01':
        raise ValueError(f'not a little-endian CDR Clock ({len(data)} bytes)')
    sec, nsec = STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec

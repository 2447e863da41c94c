"""CDR (XCDR1, little endian) for the message types the offline tools write and read.

The node graph serialises with rclpy; the offline simulator, which must run without a ROS
graph, writes the same bytes with this module (test/io/test_cdr.py checks byte equality with
``rclpy.serialization.serialize_message``). Alignment is relative to the end of the 4-byte
encapsulation header, as in Fast CDR.
"""
import struct

import numpy as np

__all__ = ['encode_joint_state', 'decode_joint_state', 'encode_float64_multi_array',
           'decode_float64_multi_array', 'JOINT_STATE', 'FLOAT64_MULTI_ARRAY']

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64_MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'
_HEADER = b'\x00\x01\x00\x00'


class _Writer:
    def __init__(self):
        self.buf = bytearray(_HEADER)

    def align(self, n):
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b'\x00' * pad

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
        arr = np.ascontiguousarray(values, dtype='<f8')
        self.u32(arr.size)
        if arr.size:
            self.align(8)
            self.buf += arr.tobytes()


class _Reader:
    def __init__(self, data):
        if bytes(data[:2]) != b'\x00\x01':
            raise ValueError(f'not little-endian CDR (header: {bytes(data[:4])!r})')
        self.data = memoryview(data)
        self.pos = 4

    def align(self, n):
        self.pos += (-(self.pos - 4)) % n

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
    w = _Writer()
    w.i32(int(stamp_ns // 1_000_000_000))
    w.u32(int(stamp_ns % 1_000_000_000))
    w.string(frame_id)
    w.strings(list(names))
    w.doubles(position)
    w.doubles(velocity)
    w.doubles(effort)
    return bytes(w.buf)


def decode_joint_state(data):
    """(stamp_ns, names, position, velocity, effort) from CDR bytes."""
    r = _Reader(data)
    sec = r.i32()
    nsec = r.u32()
    r.string()
    names = r.strings()
    return sec * 1_000_000_000 + nsec, names, r.doubles(), r.doubles(), r.doubles()


def encode_float64_multi_array(data, dims=(), data_offset=0):
    """CDR bytes of a std_msgs/Float64MultiArray; dims: [(label, size, stride), ...]."""
    w = _Writer()
    w.u32(len(dims))
    for label, size, stride in dims:
        w.string(label)
        w.u32(int(size))
        w.u32(int(stride))
    w.u32(int(data_offset))
    w.doubles(data)
    return bytes(w.buf)


def decode_float64_multi_array(data):
    """(dims [(label, size, stride)], data_offset, data) from CDR bytes."""
    r = _Reader(data)
    dims = [(r.string(), r.u32(), r.u32()) for _ in range(r.u32())]
    offset = r.u32()
    return dims, offset, r.doubles()

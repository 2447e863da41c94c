"""The nodes' 1 kHz codecs: CDR of a message layout fixed at construction (joint names, array
dimensions, tf frames) as a byte template, so that encoding fills in the stamp and the numbers
and decoding a message with the same layout reads them at fixed offsets, without building a
Python message object. A message with any other layout goes through the general decoders
(cdr.py); test/io/test_cdr_fixed.py checks both directions against rclpy's messages.
"""
import numpy as np

from exo_rmrctc.io import cdr

__all__ = ['JointStateCodec', 'ArrayCodec', 'TfMessageCodec']


class _Fixed:
    """Bytes [start, end) of a template that a message with the same layout repeats,
    compared without the alignment padding, which Fast CDR leaves uninitialised."""

    def __init__(self, writer, start, end):
        self.start, self.end = start, end
        self.bytes = bytes(writer.buf[start:end])
        keep = np.ones(end - start, dtype=bool)
        keep[[i - start for i in writer.padding if start <= i < end]] = False
        self._keep = keep
        self._kept = np.frombuffer(self.bytes, dtype=np.uint8)[keep]

    def matches(self, data):
        if data[self.start:self.end] == self.bytes:      # our own encoders: no padding noise
            return True
        got = np.frombuffer(data, dtype=np.uint8, count=self.end - self.start,
                            offset=self.start)
        return np.array_equal(got[self._keep], self._kept)


class TfMessageCodec:
    """tf2_msgs/TFMessage with fixed frames: one transform per (parent, child), all with one
    stamp. encode(stamp_ns, translations (n, 3), rotations (n, 4)) -> bytes, equal to
    encode_tf_message's."""

    def __init__(self, parents, children):
        w = cdr.Writer()
        w.u32(len(parents))
        self._pieces = []               # (bytes before the stamp, bytes stamp -> values)
        last = 0
        for parent, child in zip(parents, children):
            w.i32(0)
            w.u32(0)
            at = len(w.buf) - 8
            w.string(parent)
            w.string(child)
            w.align(8)
            self._pieces.append((bytes(w.buf[last:at]), bytes(w.buf[at + 8:])))
            w.buf += bytes(56)
            last = len(w.buf)
        self._n = len(parents)

    def encode(self, stamp_ns, translations, rotations):
        stamp = cdr.STAMP.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        values = np.concatenate((translations, rotations), axis=1).astype('<f8')
        if values.shape != (self._n, 7):
            raise ValueError(f'transforms must be {self._n} (values: {values.shape})')
        parts = []
        for (before, after), row in zip(self._pieces, values):
            parts += (before, stamp, after, row.tobytes())
        return b''.join(parts)


class JointStateCodec:
    """sensor_msgs/JointState with fixed joint names, all three arrays full (n each).

    encode(stamp_ns, position, velocity, effort) -> bytes. decode(data) -> (stamp_ns, names,
    position, velocity, effort); `names` is None when the message carries exactly these
    names in this order (the arrays are then in joint order already), else the list it
    carries. Arrays are read-only views of `data`.
    """

    def __init__(self, names, frame_id=''):
        self.names = list(names)
        n = self._n = len(names)
        w = cdr.Writer()
        w.i32(0)
        w.u32(0)
        w.string(frame_id)
        w.strings(list(names))
        offsets = [w.doubles(np.zeros(n)) for _ in range(3)]
        self._start = offsets[0]
        # every block is 8-aligned from the first, so the arrays and the counts between them
        # are one float64 body: one view to decode, one buffer to encode
        self._slices = [slice((o - offsets[0]) // 8, (o - offsets[0]) // 8 + n)
                        for o in offsets]
        self._encapsulation = bytes(w.buf[:4])
        self._layout = _Fixed(w, 12, self._start)      # frame_id, names, the first count
        self._body = np.frombuffer(bytes(w.buf[self._start:]), dtype='<f8').copy()
        self._size = len(w.buf)

    def encode(self, stamp_ns, position, velocity, effort):
        body = self._body
        body[self._slices[0]] = position
        body[self._slices[1]] = velocity
        body[self._slices[2]] = effort
        return b''.join((self._encapsulation, cdr.STAMP.pack(stamp_ns // 1_000_000_000,
                                                              stamp_ns % 1_000_000_000),
                         self._layout.bytes, body.tobytes()))

    def decode(self, data):
        if len(data) == self._size and data[:2] == b'\x00\x01' and self._layout.matches(data):
            sec, nsec = cdr.STAMP.unpack_from(data, 4)
            body = np.frombuffer(data, dtype='<f8', offset=self._start)
            s = self._slices
            return sec * 1_000_000_000 + nsec, None, body[s[0]], body[s[1]], body[s[2]]
        return cdr.decode_joint_state(data)


class ArrayCodec:
    """std_msgs/Float64MultiArray with a fixed layout (dims, data_offset) and n values.

    encode(values) -> bytes. decode(data) -> the (n,) values as a read-only view when the
    message has this layout; otherwise the general decoder's values, whatever their length
    (the caller checks it).
    """

    def __init__(self, n, dims=(), data_offset=0):
        w = cdr.array_layout(dims, data_offset)
        self._offset = w.doubles(np.zeros(n))
        self._n = n
        self._layout = _Fixed(w, 0, self._offset)
        self._size = len(w.buf)

    def encode(self, values):
        data = np.ascontiguousarray(values, dtype='<f8')
        if data.shape != (self._n,):
            raise ValueError(f'values must have {self._n} elements (values: {data.shape})')
        return self._layout.bytes + data.tobytes()

    def decode(self, data):
        values = self.decode_same_layout(data)
        return cdr.decode_float64_multi_array(data)[2] if values is None else values

    def decode_same_layout(self, data):
        """The values of a message with this layout, or None for any other."""
        if len(data) == self._size and self._layout.matches(data):
            return np.frombuffer(data, dtype='<f8', count=self._n, offset=self._offset)
        return None

"""The Float64MultiArray topics of the contract as named blocks: encoded from them, decoded to
them with their acceptance checks.

A stamped array carries its time stamp (s) in data[0] and declares ``layout.data_offset =
1``; after it come the topic's fields, each a block of n values (one per joint) or of n rows
of n (a matrix), and ``layout.dim`` labels the fields and the joint axis
(topics.layout). A message in the topic's own layout is decoded at fixed offsets through a
byte template (io/cdr_fixed.py); any other goes through the general decoder, and its fields are
read from its field label, or, for a message without one, from its length. A topic also
accepts the layouts it had before (``Topic.older``), so bags recorded before a field was
added still read.

The checks are the inputs' (docs/safety.md): bytes that do not decode are ``malformed``, no
values ``empty``, a layout of none of the accepted shapes ``wrong_length``, a value that is
not finite ``non_finite``, one beyond its field's bound (or a negative stamp)
``out_of_range``. Whether a stamp moves forward is for its consumer to tell.
"""
import numpy as np

from exo_rmrctc.core.safety.checks import value_reason
from exo_rmrctc.io import cdr
from exo_rmrctc.io import cdr_fixed

__all__ = ['Stamped', 'StampedCodec', 'PlainCodec', 'field_label', 'layout']

_FIELD_PREFIX = 'field: '


def field_label(fields):
    """The labels of a layout's rows: a matrix field of n rows is one label per row."""
    out = []
    for f in fields:
        out += [f.name] if f.rows == 1 else [f'{f.name}_{i}' for i in range(f.rows)]
    return out


def layout(fields, n):
    """layout.dim of a stamped array of these fields for n joints: [(label, size, stride)]
    for the field axis (its rows) and the joint axis; the joint axis alone for one field
    of one row."""
    joint = ('joint', n, n)
    rows = field_label(fields)
    if len(rows) <= 1:
        return [joint]
    return [(_FIELD_PREFIX + ','.join(rows), len(rows), len(rows) * n), joint]


class Stamped:
    """A decoded stamped array: t (s) and each field's block by name, views of the values
    ((n,) or (rows, n) for a matrix field)."""

    __slots__ = ('t', 'blocks')

    def __init__(self, t, blocks):
        self.t = t
        self.blocks = blocks

    def __getitem__(self, name):
        return self.blocks[name]

    def __contains__(self, name):
        return name in self.blocks

    def get(self, name, default=None):
        return self.blocks.get(name, default)


class _Layout:
    """One accepted layout of a topic: its fields, the values' slices, the bound groups."""

    def __init__(self, fields, n):
        self.fields = tuple(fields)
        self.labels = tuple(field_label(self.fields))
        self.size = 1 + len(self.labels) * n
        self.slices = []
        at = 1
        for f in self.fields:
            self.slices.append((f.name, at, at + f.rows * n, f.rows))
            at += f.rows * n
        self.n = n
        bounds = {f.bound for f in self.fields}
        self.one_bound = bounds.pop() if len(bounds) == 1 else None

    def reason(self, values):
        """The checks of values of this layout (stamp first)."""
        if self.one_bound is not None:
            why = value_reason(values, 1, self.one_bound)
        else:
            why = value_reason(values[:1], 1, 0.0)
            for f, (_name, a, b, _rows) in zip(self.fields, self.slices):
                why = why or value_reason(values[a:b], 0, f.bound)
        if why is None and values[0] < 0:
            why = 'out_of_range'
        return why

    def stamped(self, values):
        n = self.n
        blocks = {name: values[a:b] if rows == 1 else values[a:b].reshape(rows, n)
                  for name, a, b, rows in self.slices}
        return Stamped(float(values[0]), blocks)


class StampedCodec:
    """Encode and decode one stamped topic for n joints.

    encode(t, blocks) -> bytes of the layout of the fields given (the topic's own, or an older
    one); blocks maps field name -> values. decode(data) -> (Stamped, None) or (None, reason).
    """

    def __init__(self, topic, n):
        self.topic = topic
        self.n = n
        self.layouts = [_Layout(topic.fields, n)] + [
            _Layout([f for f in topic.fields if f.name in names], n) for names in topic.older]
        self._by_labels = {lay.labels: lay for lay in self.layouts}
        self._by_size = {lay.size: lay for lay in reversed(self.layouts)}
        own = self.layouts[0]
        self._template = cdr_fixed.ArrayCodec(own.size, layout(own.fields, n),
                                              data_offset=1)
        self._templates = {}

    def _template_of(self, lay):
        if lay is self.layouts[0]:
            return self._template
        if lay.labels not in self._templates:
            self._templates[lay.labels] = cdr_fixed.ArrayCodec(
                lay.size, layout(lay.fields, self.n), data_offset=1)
        return self._templates[lay.labels]

    def encode(self, t, blocks):
        names = tuple(f.name for f in self.topic.fields if f.name in blocks)
        lay = next((lay for lay in self.layouts
                    if tuple(f.name for f in lay.fields) == names), None)
        if lay is None or len(names) != len(blocks):
            raise ValueError(f'{self.topic.name}: no layout of the fields '
                             f'{sorted(blocks)} (fields: {[f.name for f in self.topic.fields]})')
        parts = [[float(t)]] + [np.ravel(blocks[f.name]) for f in lay.fields]
        return self._template_of(lay).encode(np.concatenate(parts))

    def decode(self, data):
        values = self._template.decode_same_layout(data)
        lay = self.layouts[0]
        if values is None:
            try:
                dims, _offset, values = cdr.decode_float64_multi_array(data)
            except cdr.MALFORMED:
                return None, 'malformed'
            if values.size == 0:
                return None, 'empty'
            lay = self._layout_of(dims, values.size)
            if lay is None:
                return None, 'wrong_length'
        why = lay.reason(values)
        if why is not None:
            return None, why
        return lay.stamped(values), None

    def _layout_of(self, dims, size):
        labels = next((d[0][len(_FIELD_PREFIX):].split(',') for d in dims
                       if d[0].startswith(_FIELD_PREFIX)), None)
        if labels is not None:
            lay = self._by_labels.get(tuple(labels))
        else:
            lay = self._by_size.get(size)
        return lay if lay is not None and lay.size == size else None


class PlainCodec:
    """A Float64MultiArray without stamp or layout: n values of one field (the effort command,
    as a JointGroupEffortController takes it). decode(data) -> (values, None) or (None,
    reason)."""

    def __init__(self, topic, n):
        self.topic = topic
        self.n = n
        self.bound = topic.fields[0].bound
        self._template = cdr_fixed.ArrayCodec(n)

    def encode(self, values):
        return self._template.encode(values)

    def decode(self, data):
        values = self._template.decode_same_layout(data)
        if values is None:
            try:
                values = cdr.decode_float64_multi_array(data)[2]
            except cdr.MALFORMED:
                return None, 'malformed'
            if values.size == 0:
                return None, 'empty'
            if values.shape != (self.n,):
                return None, 'wrong_length'
        why = value_reason(values, 0, self.bound)
        return (None, why) if why is not None else (values, None)

"""The contract's Float64MultiArray codecs (io/arrays.py): named blocks both ways, every reason
an input is dropped for, and the layouts a topic accepts."""
import math

import numpy as np
import pytest

from exo_rmrctc.io import cdr
from exo_rmrctc.io import topics
from exo_rmrctc.io.arrays import layout

N = 7
MODEL = topics.by_name(topics.MODEL_STATE)


def _blocks(rng, topic):
    return {f.name: rng.normal(size=(f.rows, N) if f.rows > 1 else N) for f in topic.fields}


@pytest.mark.parametrize('name', [topics.REFERENCE, topics.MODEL_STATE, topics.MODEL_RESTART,
                                  topics.FRICTION])
def test_stamped_topics_round_trip_as_named_blocks(rng, name):
    topic = topics.by_name(name)
    codec = topic.codec(N)
    blocks = _blocks(rng, topic)
    data = codec.encode(12.5, blocks)
    dims, offset, values = cdr.decode_float64_multi_array(data)
    assert offset == 1 and dims == layout(topic.fields, N) and values[0] == 12.5
    for decoded in (codec.decode(data)[0],                       # the byte template
                    codec.decode(cdr.encode_float64_multi_array(values))[0]):   # no layout
        assert decoded.t == 12.5
        for field, value in blocks.items():
            np.testing.assert_array_equal(decoded[field], value)


def test_commands_are_plain_arrays():
    codec = topics.by_name(topics.COMMANDS).codec(N)
    data = codec.encode(np.arange(7.0))
    assert cdr.decode_float64_multi_array(data) == ([], 0, pytest.approx(np.arange(7.0)))
    np.testing.assert_array_equal(codec.decode(data)[0], np.arange(7.0))


@pytest.mark.parametrize('name, values, reason', [
    (topics.MODEL_STATE, [], 'empty'),
    (topics.MODEL_STATE, [1.0] + [0.0] * 27, 'wrong_length'),
    (topics.MODEL_STATE, [1.0] + [math.nan] * 28, 'non_finite'),
    (topics.MODEL_STATE, [1.0] + [1e9] * 28, 'out_of_range'),
    (topics.MODEL_STATE, [-1.0] + [0.0] * 28, 'out_of_range'),          # a negative stamp
    (topics.MODEL_STATE, [1.8e9] + [0.0] * 28, None),                   # a 2027 stamp is fine
    (topics.REFERENCE, [1.0] + [0.0] * 20, 'wrong_length'),
    (topics.REFERENCE, [1.0] + [math.inf] * 21, 'non_finite'),
    (topics.REFERENCE, [1.0] + [1e9] * 21, 'out_of_range'),
    (topics.REFERENCE, [1.0] + [1e5] * 21, None),       # any finite reference: the model clamps
    (topics.MODEL_RESTART, [1.0] + [60.0] * 14, 'out_of_range'),
    (topics.COMMANDS, [], 'empty'),
    (topics.COMMANDS, [1.0] * 6, 'wrong_length'),
    (topics.COMMANDS, [math.inf] + [0.0] * 6, 'non_finite'),
    (topics.COMMANDS, [1501.0] + [0.0] * 6, 'out_of_range'),
    (topics.COMMANDS, [1499.0] + [0.0] * 6, None),
])
def test_every_bad_array_is_dropped_for_its_reason(name, values, reason):
    decoded, why = topics.by_name(name).codec(N).decode(cdr.encode_float64_multi_array(values))
    assert why == reason and (decoded is None) == (reason is not None)


def test_bytes_that_are_not_an_array_are_malformed():
    codec = MODEL.codec(N)
    good = codec.encode(1.0, _blocks(np.random.default_rng(1), MODEL))
    for data in (good[:-8], b'\x00\x01\x00\x00\xff', b'junk'):
        assert codec.decode(data) == (None, 'malformed')
    assert topics.by_name(topics.COMMANDS).codec(N).decode(b'junk') == (None, 'malformed')


def test_a_layout_labelled_with_other_fields_is_the_wrong_length(rng):
    dims = [('field: position,velocity,acceleration,torque', 4, 28), ('joint', 7, 7)]
    data = cdr.encode_float64_multi_array(rng.normal(size=29), dims, data_offset=1)
    assert MODEL.codec(N).decode(data) == (None, 'wrong_length')

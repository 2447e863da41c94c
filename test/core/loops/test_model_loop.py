"""The model node's loop without ROS (core/loops/model.py), driven directly with chosen
times: clamped references, a stale reference held, the tick grid."""
from loop_helpers import _config
from loop_helpers import _loops
from loop_helpers import _ref
from loop_helpers import MS
from loop_helpers import setup_fixture  # noqa: F401 (the `setup` fixture)
import numpy as np


def test_model_clamps_holds_a_stale_reference_and_ticks_on_its_grid(setup):
    config = _config(False)
    loop = _loops(config, setup)[2]
    n = loop.n
    zero = np.zeros(n)
    ref = _ref(0.0042, zero, zero, zero)
    ticks, reason, _ = loop.on_reference(ref, 0.0)
    assert reason is None and ticks == [] and loop.next_tick_ns == 10 * MS
    ticks, _, _ = loop.on_reference(_ref(0.0251, zero, zero, zero), 0.02)
    assert [t for t, _s in ticks] == [10 * MS, 20 * MS]        # every tick passed, in turn
    assert loop.on_reference(ref, 0.03)[1] == 'stamp_backwards'
    assert loop.on_reference(None, 0.03, 'malformed')[1] == 'malformed'
    outside = _ref(0.03, np.full(n, 10.0), zero, zero)
    _, reason, clamped = loop.on_reference(outside, 0.03)
    assert reason is None and clamped and loop.clamped == 1
    # no reference for reference_timeout_s: the model holds its position at rest
    assert loop.watch(40 * MS, 0.03 + loop.timeout / 2) == []
    held = loop.watch(200 * MS, 0.03 + 2 * loop.timeout)
    assert held and loop.mode == 'HOLDING (reference stale)' and loop.hold_episodes == 1
    loop.on_reference(_ref(0.25, zero, zero, zero), 0.3)
    assert loop.mode == 'running'

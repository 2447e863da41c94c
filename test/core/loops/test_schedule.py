"""The two ways the graph's time runs (core/loops/schedule.py), as the loops meet them:
lockstep's controller answers each state with its own step's model tick, in any arrival
order, drops the states whose tick never came, and the loops stepped in lockstep equal the
offline simulator."""
from loop_helpers import _config
from loop_helpers import _controller
from loop_helpers import _lockstep_run
from loop_helpers import _model
from loop_helpers import _state
from loop_helpers import _tick
from loop_helpers import MS
from loop_helpers import REALISTIC
from loop_helpers import setup_fixture  # noqa: F401 (the `setup` fixture)
import numpy as np
import pytest

from exo_rmrctc.core.control.laws import CONTROLLER_NAMES
from exo_rmrctc.core.loops.schedule import LOCKSTEP_STATES_KEPT
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate


def test_controller_lockstep_waits_for_the_tick_its_step_needs(setup):
    def history():
        loop = _controller(True, setup)
        _model(loop.on_model(_tick(loop, 0.0)))
        for k in range(1, 10):
            assert _state(loop.on_state(k * MS, None, q, qd, 0))[0][0] == k * MS
        # needs the 10 ms tick
        assert _state(loop.on_state(10 * MS, None, q, qd, 0)) == (None, None)
        commands, _ = _model(loop.on_model(_tick(loop, 0.010)))
        assert [c[0] for c in commands] == [10 * MS]
        _model(loop.on_model(_tick(loop, 0.020)))
        return loop
    q, qd = np.zeros(7), np.zeros(7)
    # in a replay the next period's tick can arrive before the last state of this one: that
    # state still gets the tick of its own period, and is answered as if in order
    later = _tick(history(), 0.030, pose=0.2)    # another pose: shows which tick is used
    overtaken, in_order = history(), history()
    overtaken.on_model(later)
    command, _ = _state(overtaken.on_state(29 * MS, None, q, qd, 0))
    expected, _ = _state(in_order.on_state(29 * MS, None, q, qd, 0))
    assert command[0] == expected[0] == 29 * MS
    np.testing.assert_array_equal(command[1], expected[1])
    in_order.on_model(later)
    np.testing.assert_array_equal(_state(overtaken.on_state(30 * MS, None, q, qd, 0))[0][1],
                                  _state(in_order.on_state(30 * MS, None, q, qd, 0))[0][1])


def _replay(setup, events):
    """A lockstep controller fed ('tick' | 'state', step) events; its commands in order."""
    loop = _controller(True, setup)
    commands = []
    for kind, k in events:
        if kind == 'tick':
            tick = _tick(loop, k * 1e-3, pose=0.1 + 0.01 * k / loop.schedule.grid.ratio)
            commands += _model(loop.on_model(tick))[0]
        else:
            q, qd = np.full(loop.n, 0.1 + 1e-4 * k), np.full(loop.n, 0.01)
            command, reason = _state(loop.on_state(k * MS, None, q, qd, 0))
            assert reason is None
            commands += [] if command is None else [(command[0], command[1].copy())]
    return loop, commands


def _events(order, steps=100, ratio=10):
    """A replay's arrival orders: as stepped; a lagging controller's, which takes a run of
    states and then the ticks that came meanwhile; and ticks that overtake the states."""
    if order == 'in step':
        return [e for k in range(steps)
                for e in ([('tick', k)] if k % ratio == 0 else []) + [('state', k)]]
    run = 3 * ratio
    events = []
    for start in range(0, steps, run):
        end = min(start + run, steps)
        states = [('state', k) for k in range(start, end)]
        ticks = [('tick', k) for k in range(start, end, ratio)]
        if order == 'states first':
            events += states + ticks
        else:
            ahead = [('tick', end)] if end < steps else []
            events += [e for e in ticks + ahead if e not in events] + states
    return events


@pytest.mark.parametrize('order', ['states first', 'ticks ahead'])
def test_controller_lockstep_answers_a_replay_in_any_arrival_order(setup, order):
    # a replay does not wait for the commands: a controller that lags takes many states at
    # once, and each must still be answered, in order, with its own step's tick
    _, expected = _replay(setup, _events('in step'))
    loop, commands = _replay(setup, _events(order))
    assert [c[0] for c in commands] == [c[0] for c in expected] == [k * MS
                                                                    for k in range(100)]
    np.testing.assert_array_equal([c[1] for c in commands], [c[1] for c in expected])
    assert len({c[1].tobytes() for c in commands}) == len(commands)      # 100 torques
    assert loop.rejects['joint_states'].total == 0


def test_controller_lockstep_drops_and_counts_states_whose_tick_never_came(setup):
    events = [e for e in _events('in step', steps=40) if e != ('tick', 10)]     # lost
    loop, commands = _replay(setup, events)
    assert [c[0] // MS for c in commands] == list(range(10)) + list(range(20, 40))
    assert loop.rejects['joint_states'].counts['no_model_tick'] == 10
    # states that wait longer than LOCKSTEP_STATES_KEPT for their tick: the oldest go
    extra = 5
    loop, commands = _replay(setup, [('state', k) for k in range(
        LOCKSTEP_STATES_KEPT + extra)] + [('tick', 0)])
    assert loop.rejects['joint_states'].counts['no_model_tick'] == extra
    assert [c[0] // MS for c in commands] == list(range(extra, 10))


def test_lockstep_loops_equal_the_offline_simulator():
    config = _config(True)
    setup = build_setup(config)
    _plant, qs = _lockstep_run(setup, config, 500)
    offline = simulate(build_setup(_config(False)), 'rmrctc', duration=0.499)
    np.testing.assert_allclose(qs, offline.q[:500], atol=1e-12, rtol=0)


def test_lockstep_loops_with_encoders_equal_the_offline_simulator():
    # the plant loop reads its state through the same encoder and velocity estimate as the
    # offline simulator does
    sensors = {'encoder_bits': 12, 'velocity_filter_hz': 100.0}
    config = _config(True, **sensors)
    _plant, qs = _lockstep_run(build_setup(config), config, 500)
    offline = simulate(build_setup(_config(False, **sensors)), 'rmrctc', duration=0.499)
    exact = simulate(build_setup(_config(False)), 'rmrctc', duration=0.499)
    np.testing.assert_allclose(qs, offline.q[:500], atol=1e-12, rtol=0)
    assert np.abs(offline.q - exact.q).max() > 1e-5


@pytest.mark.parametrize('controller', CONTROLLER_NAMES)
def test_lockstep_loops_equal_the_offline_simulator_for_each_controller(controller):
    # the realistic set: another person, a payload, friction unlike tau_f, an 18-bit encoder
    # with a velocity estimate and one period of command delay, which the plant loop applies
    over = {'/**': {'scenario': 'simultaneous', 'controller': controller}}
    config = load_config(REALISTIC, {'/**': dict(over['/**'], lockstep=True)})
    _plant, qs = _lockstep_run(build_setup(config), config, 500)
    offline = simulate(build_setup(load_config(REALISTIC, over)), duration=0.499)
    assert offline.meta['controller'] == controller
    np.testing.assert_allclose(qs, offline.q[:500], atol=1e-12, rtol=0)

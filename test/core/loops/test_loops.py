"""The runtime loops without ROS: every behaviour the graph's process tests cover, driven
directly with chosen times (stale input, gaps, timeouts, e-stop, garbage, resume ramp,
lockstep stepping)."""
import numpy as np
import pytest

from exo_rmrctc.config import packaged
from exo_rmrctc.core.control.laws import CONTROLLER_NAMES
from exo_rmrctc.core.loops.controller import ControllerLoop
from exo_rmrctc.core.loops.model import ModelLoop
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.loops.plant import PlantLoop
from exo_rmrctc.core.loops.restart import RESTART_REPEAT_S
from exo_rmrctc.core.safety.checks import damping_torque
from exo_rmrctc.core.loops.schedule import LOCKSTEP_STATES_KEPT
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io import topics
from exo_rmrctc.io.arrays import Stamped

MS = 1_000_000
REALISTIC = packaged('realistic.yaml')
MOTION = ('position', 'velocity', 'acceleration')


def _sample(t, *blocks, names=MOTION + ('effort',)):
    """A decoded stamped array (what the contract's codec hands a loop): writable blocks."""
    return Stamped(float(t), {name: np.array(b, dtype=float) for name, b in zip(names, blocks)})


def _tick_of(tick_ns, s):
    """The /exo/model_state tick of a ModelLoop's sample (with its mass matrix, if any)."""
    if s.mass is None:
        return _sample(tick_ns * 1e-9, s.q, s.qd, s.qdd, s.tau)
    return _sample(tick_ns * 1e-9, s.q, s.qd, s.qdd, s.tau, s.mass,
                   names=MOTION + ('effort', 'mass'))


def _ref(t, q, qd, qdd):
    return _sample(t, q, qd, qdd, names=MOTION)


def _config(lockstep, velocity_filter_hz=0.0, **plant):
    return load_config(overrides={'/**': {'scenario': 'simultaneous', 'lockstep': lockstep,
                                          'velocity_filter_hz': velocity_filter_hz},
                                  'plant_simulator': plant})


@pytest.fixture(scope='module')
def setup():
    return build_setup(_config(False))


def _tick(loop, t, pose=0.1):
    """A model tick at t (s) holding the pose at rest (rad), no torque."""
    n = loop.n
    return _sample(t, np.full(n, pose) if np.isscalar(pose) else pose, np.zeros(n),
                   np.zeros(n), np.zeros(n))


def _loops(config, setup):
    """The plant, controller and model loops of a configuration, each with its schedule."""
    plant, ctrl, model = (config[s] for s in ('plant_simulator', 'joint_controller',
                                               'model_node'))
    return (PlantLoop(plant, setup, schedule_from(plant)),
            ControllerLoop(ctrl, setup, schedule_from(ctrl)),
            ModelLoop(model, setup.model, schedule_from(model)))


def _controller(lockstep, setup, config=None):
    p = (config or _config(lockstep))['joint_controller']
    return ControllerLoop(p, setup, schedule_from(p))


def _state(out):
    """(the one command of an Answer or None, its reject reason)."""
    assert len(out.commands) <= 1, out.commands
    return (out.commands[0] if out.commands else None), out.reject


def _model(out):
    """(the commands of an Answer, its reject reason)."""
    return out.commands, out.reject


class _Requests:
    """The model restarts a controller's answers ask for, taken one by one."""

    def __init__(self):
        self.seen = []

    def __call__(self, out):
        if out.restart is not None:
            self.seen.append(out.restart)
        return out

    def take(self):
        return self.seen.pop(0) if self.seen else None


def test_controller_answers_each_state_and_rejects_garbage(setup):
    loop = _controller(False, setup)
    n, names = loop.n, loop.names
    q, qd = np.zeros(n), np.zeros(n)
    assert _state(loop.on_state(10 * MS, None, q, qd, 10 * MS)) == (None, None)   # no model yet
    assert loop.mode == 'waiting for the model'
    commands, reason = _model(loop.on_model(_tick(loop, 0.010)))
    assert reason is None and [c[0] for c in commands] == [10 * MS]   # the waiting state
    # garbage of every kind is dropped and counted, nothing is answered
    bad = [(names[:6] + ['elbow'], q, qd, 'joint_names'), ([], [], [], 'empty'),
           (names, q[:6], qd, 'wrong_length'), (names, np.full(n, np.nan), qd, 'non_finite'),
           (names, q, np.full(n, 1e6), 'out_of_range')]
    for k, (nm, qq, vv, why) in enumerate(bad):
        assert _state(loop.on_state((11 + k) * MS, nm, qq, vv, (11 + k) * MS)) == (None, why)
    assert _state(loop.on_state(9 * MS, None, q, qd, 20 * MS)) == (None, 'stamp_backwards')
    assert _state(loop.on_state(20 * MS, None, q, qd, 60 * MS)) == (None, 'stamp_too_old')
    assert _model(loop.on_model(None, 'malformed')) == ([], 'malformed')
    assert _model(loop.on_model(_tick(loop, 0.005))) == ([], 'stamp_backwards')
    assert _model(loop.on_model(None, 'wrong_length')) == ([], 'wrong_length')
    assert loop.rejects['model_state'].counts['wrong_length'] == 1
    counts = loop.rejects['joint_states'].counts
    assert [counts[r] for r in ('joint_names', 'empty', 'wrong_length', 'non_finite',
                                'out_of_range', 'stamp_backwards', 'stamp_too_old')] == [1] * 7
    # names in another order are matched, and the arrays reordered
    order = list(reversed(names))
    command, reason = _state(loop.on_state(21 * MS, order, q[::-1], qd[::-1], 21 * MS))
    assert reason is None and command is not None


def test_controller_safe_torque_on_a_stale_model_and_a_ramped_resume(setup):
    loop = _controller(False, setup)
    n = loop.n
    q, qd = np.full(n, 0.1), np.full(n, 0.2)          # the leg where the model is
    safe = damping_torque(qd, loop.supervisor.damping, loop.supervisor.effort_limit)
    _model(loop.on_model(_tick(loop, 0.0)))
    # it starts in the safe torque (it may start next to a moving leg) and ramps in
    first, _ = _state(loop.on_state(1 * MS, None, q, qd, 1 * MS))
    np.testing.assert_allclose(first[1], safe)
    commands = [_state(loop.on_state(k * MS, None, q, qd, k * MS))[0][1]
                for k in range(2, 40)]
    steps = np.abs(np.diff(commands, axis=0)).max()
    assert loop.mode == 'running' and steps < 5.0
    # the model tick ages past model_timeout_s: safe torque until a fresh one comes
    stale_ms = int(loop.model_timeout * 1e3) + 5
    command, _ = _state(loop.on_state(stale_ms * MS, None, q, qd, stale_ms * MS))
    assert loop.mode == 'safe'
    np.testing.assert_allclose(command[1], safe)
    entries = loop.supervisor.safe_entries
    _model(loop.on_model(_tick(loop, stale_ms * 1e-3)))
    _state(loop.on_state((stale_ms + 1) * MS, None, q, qd, (stale_ms + 1) * MS))
    assert loop.mode == 'running' and loop.supervisor.safe_entries == entries
    assert loop.supervisor.ramp.since is not None                 # ramping back in


def test_controller_gap_in_states_means_safe_then_ramp(setup):
    loop = _controller(False, setup)
    q, qd = np.full(loop.n, 0.1), np.zeros(loop.n)          # the leg where the model is
    for k in range(0, 300):
        if k % 10 == 0:
            _model(loop.on_model(_tick(loop, k * 1e-3)))
        _state(loop.on_state(k * MS, None, q, qd, k * MS))
    assert loop.mode == 'running'
    _model(loop.on_model(_tick(loop, 0.300)))
    entries = loop.supervisor.safe_entries
    gap = 300 + int(loop.gap_timeout * 1e3) + 10
    _model(loop.on_model(_tick(loop, gap * 1e-3)))
    _state(loop.on_state(gap * MS, None, q, qd, gap * MS))
    assert loop.supervisor.safe_entries == entries + 1
    assert loop.supervisor.ramp.since is not None


def test_controller_estop_latches_until_reset(setup):
    loop = _controller(True, setup)
    q, qd = np.zeros(loop.n), np.full(loop.n, 0.3)
    _model(loop.on_model(_tick(loop, 0.0)))
    loop.estop.on_message(True)
    command, _ = _state(loop.on_state(1 * MS, None, q, qd, 0))
    assert loop.mode == 'estop'
    np.testing.assert_allclose(command[1], damping_torque(qd, loop.supervisor.damping,
                                                          loop.supervisor.effort_limit))
    loop.estop.on_message(False)
    _state(loop.on_state(2 * MS, None, q, qd, 0))
    assert loop.mode == 'estop'                                    # still latched
    assert loop.estop.reset()[0]
    _state(loop.on_state(3 * MS, None, q, qd, 0))
    assert loop.mode == 'running'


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


def _lockstep_run(setup, config, steps, estop_at=None):
    """Plant, controller and model loops in lockstep, as the graph schedules them."""
    plant, ctrl, model = _loops(config, setup)
    plant.start()
    qs = []
    schedule = schedule_from(config['/**'])
    for k in range(steps):
        if k == estop_at:
            plant.estop.on_message(True)
        t_ns, clock = plant.publish_step()
        qs.append(plant.plant.q.copy())
        if clock:                   # the trajectory publisher's samples of this clock period
            for stamp_ns in schedule.reference_ticks_ns(t_ns):
                ref = setup.trajectory.sample_at(stamp_ns * 1e-9)
                for tick_ns, s in model.on_reference(_ref(stamp_ns * 1e-9, *ref), 0.0)[0]:
                    _model(ctrl.on_model(_tick_of(tick_ns, s)))
        command, _ = _state(ctrl.on_state(t_ns, None, *plant.measured(), 0))
        assert plant.on_command(command[1], 0, 0.0) == (None, k)
    return plant, np.array(qs)


def _compiled_forms():
    """Every compiled kernel of the core, with the number of argument-type forms loaded."""
    import importlib
    import pkgutil

    import exo_rmrctc.core as core
    from numba.core.registry import CPUDispatcher
    forms = {}
    for info in pkgutil.iter_modules(core.__path__):
        for obj in vars(importlib.import_module(f'exo_rmrctc.core.{info.name}')).values():
            if isinstance(obj, CPUDispatcher):
                forms[f'{obj.py_func.__module__}.{obj.__name__}'] = len(obj.signatures)
    return forms


@pytest.mark.parametrize('lockstep, driver', [(True, False), (False, False), (False, True)])
def test_the_loops_first_inputs_load_no_compiled_kernel(setup, lockstep, driver):
    # Each loop loads its kernels when it is built, for the inputs as the nodes decode them
    # (read-only views of the message bytes). A kernel first met at the first message would
    # stall the loop there: a few ms from numba's cache, and without it (a fresh install)
    # hundreds of ms of compiling, during which the controller fell 40 states behind.
    # driver: the states as joint_state_broadcaster publishes them (more joints, another
    # order), which the general decoder reads.
    from exo_rmrctc.io import cdr
    config = _config(lockstep, velocity_filter_hz=200.0)     # the encoder's estimate too
    plant, ctrl, model = _loops(config, setup)
    n = plant.n
    states = cdr.JointStateCodec(plant.names)
    references = topics.by_name(topics.REFERENCE).codec(n)
    ticks = topics.by_name(topics.MODEL_STATE).codec(n)
    commands = topics.by_name(topics.COMMANDS).codec(n)
    before = _compiled_forms()
    plant.start()
    answered = 0
    for k in range(25):
        t_ns = k * MS
        if lockstep:
            plant.publish_step()
        else:           # a late cycle, an early one and a stall: spans of other lengths
            t_ns += {12: 400_000, 13: 100_000, 17: 5 * MS}.get(k, 0) + (5 * MS if k > 17 else 0)
            plant.cycle(t_ns, t_ns * 1e-9, k)
        if k % 10 == 0:
            ref = dict(zip(MOTION, setup.trajectory.sample_at(t_ns * 1e-9)))
            out, reason, _ = model.on_reference(
                *references.decode(references.encode(t_ns * 1e-9, ref))[:1], t_ns * 1e-9)
            assert reason is None
            for tick_ns, s in out:
                tick = {'position': s.q, 'velocity': s.qd, 'acceleration': s.qdd,
                        'effort': s.tau, 'mass': s.mass}
                _model(ctrl.on_model(*ticks.decode(ticks.encode(tick_ns * 1e-9, tick))))
        q, qd = plant.measured()
        if driver:
            names = ['right_knee', *plant.names[3:], 'toe', *plant.names[:3]]
            where = [names.index(j) for j in plant.names]
            q9, qd9 = np.zeros(9), np.full(9, np.nan)
            q9[where], qd9[where] = q, qd
            q, qd = q9, qd9
        else:
            names = plant.names
        stamp, names, q, qd, _ = states.decode(cdr.encode_joint_state(
            t_ns, names, q, qd, np.zeros(len(names))))
        command, reason = _state(ctrl.on_state(stamp, names, q, qd, t_ns))
        assert reason is None and command is not None
        values, reason = commands.decode(commands.encode(command[1]))
        reason, _ = plant.on_command(values, t_ns, t_ns * 1e-9, reason)
        assert reason is None
        answered += 1
    assert answered == 25
    assert _compiled_forms() == before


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


@pytest.mark.parametrize('controller, accepted', [('rmrctc', True),
                                                  ('rmrctc-observer', False)])
def test_a_model_tick_of_the_older_layout_serves_a_controller_without_the_mass(controller,
                                                                              accepted):
    config = load_config(REALISTIC, {'/**': {'controller': controller}})
    ctrl = _controller(False, build_setup(config), config)
    codec = topics.by_name(topics.MODEL_STATE).codec(ctrl.n)
    zero = np.zeros(ctrl.n)
    old = codec.encode(0.01, {'position': zero, 'velocity': zero, 'acceleration': zero,
                              'effort': zero})
    out = ctrl.on_model(*codec.decode(old))
    assert out.reject == (None if accepted else 'no_mass')


def test_plant_estop_in_lockstep_applies_the_safe_torque_from_that_step():
    config = _config(True)
    setup = build_setup(config)
    plant, _ = _lockstep_run(setup, config, 300, estop_at=200)
    assert plant.mode == 'estop' and plant.estop.engagements == 1
    expected = damping_torque(plant.plant.qd, plant.guard.supervisor.damping,
                              plant.guard.supervisor.effort_limit)
    t_ns, _ = plant.publish_step()
    plant.on_command(np.full(plant.n, 50.0), 0, 0.0)
    np.testing.assert_allclose(plant.plant.applied, expected)


def test_plant_command_timeout_safe_torque_then_ramp(setup):
    config = _config(False, start_paused=False)
    plant = _loops(config, setup)[0]
    timeout = config['plant_simulator']['command_timeout_s']
    plant.cycle(0, 0.0, 0)
    assert plant.mode == 'safe'                          # no command yet
    for why in ('wrong_length', 'non_finite', 'malformed'):        # as the codec says
        assert plant.on_command(None, 0, 0.0, why) == (why, None)
    assert plant.guard.rejects.total == 3 and plant.guard.commands == 0
    t = 0.0
    for k in range(100):
        t = k * 1e-3
        plant.on_command(np.zeros(plant.n), 0, t)
        plant.cycle(int(t * 1e9) + 1, t, k)
    assert plant.mode == 'running'
    # commands stop: after the timeout, the safe torque
    k = 100
    while k * 1e-3 <= t + timeout + 0.01:
        qd = plant.plant.qd.copy()
        plant.cycle(k * MS + 1, k * 1e-3, k)
        k += 1
    late = k * 1e-3
    assert plant.mode == 'safe' and plant.guard.watchdog.expirations == 1
    assert plant.guard.supervisor.safe_entries == 2
    np.testing.assert_allclose(plant.plant.applied, damping_torque(
        qd, plant.guard.supervisor.damping, plant.guard.supervisor.effort_limit), atol=1e-9)
    # commands return: blended in from the safe torque
    plant.on_command(np.zeros(plant.n), 0, late + 0.001)
    plant.cycle(k * MS + 2 * MS, late + 0.002, k + 1)
    assert plant.mode == 'running' and plant.guard.supervisor.ramp.since is not None


def test_plant_integrates_a_stall_as_elapsed_time_capped(setup):
    # a 199 ms stall integrates MAX_STEP periods, as that many cycles one period apart
    # would, and the encoder has read each of them: its velocity estimate is theirs
    from exo_rmrctc.core.loops.plant import MAX_STEP
    config = _config(False, velocity_filter_hz=200.0, start_paused=False)
    stalled, stepped = _loops(config, setup)[0], _loops(config, setup)[0]
    for plant in (stalled, stepped):
        plant.cycle(1 * MS, 0.001, 0)
        plant.measured()
    before = stalled.plant.q.copy()
    stalled.cycle(200 * MS, 0.2, 1)
    for k in range(1, MAX_STEP + 1):
        stepped.cycle((1 + k) * MS, (1 + k) * 1e-3, k)
        if k < MAX_STEP:
            stepped.measured()
    assert np.abs(stalled.plant.q - before).max() > 0
    assert not stalled.encoder.exact
    np.testing.assert_allclose(stalled.plant.q, stepped.plant.q, rtol=0, atol=1e-12)
    for read_stalled, read_stepped in zip(stalled.measured(), stepped.measured()):
        np.testing.assert_allclose(read_stalled, read_stepped, rtol=0, atol=1e-9)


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


def _reference(setup, t):
    return _ref(t, *setup.trajectory.sample_at(t))


def test_model_restarts_from_the_measured_pose_and_rejoins_smoothly(setup):
    config = _config(False)
    loop = _loops(config, setup)[2]
    for k in range(200):                                  # 2 s of ticks on the reference
        loop.on_reference(_reference(setup, k * 0.01), k * 0.01)
    pose, velocity = np.radians(np.linspace(-20, 20, loop.n)), np.full(loop.n, 0.1)
    assert loop.on_restart(_sample(2.0005, pose, velocity, names=MOTION[:2])) is None
    assert loop.on_restart(None, 'wrong_length') == 'wrong_length'
    samples = []
    for k in range(200, 500):
        ticks = loop.on_reference(_reference(setup, k * 0.01), k * 0.01)[0]
        samples += [s for _t, s in ticks]
    first = samples[1]                                    # the tick at 2.01 s: restarted
    assert first.t == pytest.approx(2.01)
    np.testing.assert_allclose(first.q, pose, atol=1e-12)
    np.testing.assert_allclose(first.qd, velocity, atol=1e-12)
    assert loop.restarts == 1 and loop.mode == 'running'   # rejoined after rejoin_s
    # led back, not pulled: no acceleration beyond what the blend itself asks for
    rejoin = config['model_node']['rejoin_s']
    distance = np.abs(np.array([setup.trajectory.sample_at(s.t)[0] for s in samples]) -
                      pose).max()
    peak = max(np.abs(s.qdd).max() for s in samples[1:int(rejoin / 0.01)])
    assert peak < 10.0 * distance / rejoin ** 2 + 5.0, peak
    # and back on the reference once the blend is over
    last = samples[-1]
    q_ref = setup.trajectory.sample_at(last.t)[0]
    assert np.abs(last.q - q_ref).max() < np.radians(0.1)


def test_controller_restarts_the_model_after_a_long_safe_period_only(setup):
    config = _config(False)
    loop = _controller(False, setup, config)
    after = config['joint_controller']['model_restart_after_s']
    n = loop.n
    here = np.full(n, 0.1)                       # where the model is (_tick)
    # a leg that sagged away from it, at most 3 deg beyond its range (its end stops are 5)
    away = np.minimum(np.full(n, 0.5), loop.upper + np.radians(3.0))
    zero = np.zeros(n)
    requests = _Requests()

    def step(ms, q):
        if ms % 10 == 0:
            _model(loop.on_model(_tick(loop, ms * 1e-3)))
        return _state(requests(loop.on_state(ms * MS, None, q, zero, ms * MS)))[0]

    for ms in range(0, 300):                     # the start: resumes, the leg at the model
        step(ms, here)
    assert loop.mode == 'running' and requests.take() is None
    # a short e-stop: no restart (the leg sagged less than max_following_error_deg)
    sagged = here + np.radians(5.0)
    loop.estop.on_message(True)
    for ms in range(300, 300 + int(after * 500)):
        step(ms, sagged)
    loop.estop.on_message(False)
    loop.estop.reset()
    ms = 300 + int(after * 500)
    step(ms, sagged)
    assert loop.mode == 'running' and requests.take() is None
    # a long one, the leg away from the model: a restart from the measured pose, the safe
    # torque until the restarted model's first tick, then control again
    loop.estop.on_message(True)
    start = ms + 1
    for ms in range(start, start + int(after * 1e3) + 20):
        step(ms, away)
    loop.estop.on_message(False)
    loop.estop.reset()
    ms += 1
    step(ms, away)
    request = requests.take()
    assert request is not None and request[0] == ms * MS and not request[3]
    np.testing.assert_allclose(request[1], away)
    assert requests.take() is None and loop.restart.restarts == 1
    assert 'restarting the model' in loop.diagnostics()['mode']
    # the request is late: the ticks after it still come from the model that has not
    # restarted (at `here`), and do not count; after RESTART_REPEAT_S it is sent again
    asked = ms
    while ms - asked < RESTART_REPEAT_S * 1e3:
        ms += 1
        step(ms, away)
        assert loop.supervisor.mode != 'running', ms     # held for the restarted tick
        if ms - asked < RESTART_REPEAT_S * 1e3:
            assert requests.take() is None
    again = requests.take()
    assert again is not None and again[0] == ms * MS and loop.restart.restarts == 1
    assert again[3]                                      # sent again
    assert loop.diagnostics()['model_restart_requests'] == 2
    # the restarted model's first tick starts at the pose asked for
    while (ms + 1) % 10:
        ms += 1
        step(ms, away)
        assert loop.supervisor.mode != 'running'
    ms += 1
    restarted = np.clip(away, loop.lower, loop.upper)    # as ModelLoop takes the request
    _model(loop.on_model(_tick(loop, ms * 1e-3, pose=restarted)))
    _state(requests(loop.on_state(ms * MS, None, away, zero, ms * MS)))
    assert loop.mode == 'running' and loop.supervisor.ramp.since is not None
    assert requests.take() is None


def test_controller_resumes_on_the_model_restarted_at_the_clipped_pose(setup):
    """A sagged leg resting on its end stop, beyond the range of motion: the model restarts
    from the pose clipped to the range, and that tick is the one to resume on."""
    config = _config(False)
    loop = _controller(False, setup, config)
    after = config['joint_controller']['model_restart_after_s']
    n = loop.n
    zero = np.zeros(n)
    beyond = loop.upper + np.radians(3.0)
    requests = _Requests()
    for ms in range(0, 100):
        if ms % 10 == 0:
            _model(loop.on_model(_tick(loop, ms * 1e-3)))
        _state(loop.on_state(ms * MS, None, np.full(n, 0.1), zero, ms * MS))
    loop.estop.on_message(True)
    for ms in range(100, 100 + int(after * 1e3) + 20):
        if ms % 10 == 0:
            _model(loop.on_model(_tick(loop, ms * 1e-3)))
        _state(loop.on_state(ms * MS, None, beyond, zero, ms * MS))
    loop.estop.on_message(False)
    loop.estop.reset()
    ms += 1
    _state(requests(loop.on_state(ms * MS, None, beyond, zero, ms * MS)))
    np.testing.assert_allclose(requests.take()[1], beyond)
    tick = (ms // 10 + 1) * 10                     # the model's next tick
    for k in range(ms + 1, tick):
        _state(loop.on_state(k * MS, None, beyond, zero, k * MS))
    # what ModelLoop.on_restart makes of the request
    model = _loops(config, setup)[2]
    model.on_restart(_sample(tick * 1e-3 - 0.005, beyond, zero, names=MOTION[:2]))
    clipped = model.restart[1]
    assert np.all(clipped < beyond - np.radians(2.0))
    _model(loop.on_model(_tick(loop, tick * 1e-3, pose=clipped)))
    _state(loop.on_state(tick * MS, None, beyond, zero, tick * MS))
    assert loop.mode == 'running' and loop.diagnostics()['model_restart_requests'] == 1


def test_a_following_error_fault_holds_the_safe_torque_then_restarts_the_model(setup):
    """A leg further than max_following_error_deg from the model while the PID drives it (a
    loop whose delays outgrew its gains): safe torque from that state on, for
    model_restart_after_s, then the restart of any long safe period."""
    config = _config(False)
    p = config['joint_controller']
    loop = _controller(False, setup, config)
    n = loop.n
    zero = np.zeros(n)
    here = np.full(n, 0.1)                       # where the model is (_tick)
    requests = _Requests()

    def step(ms, q, qd=zero):
        if ms % 10 == 0:
            _model(loop.on_model(_tick(loop, ms * 1e-3)))
        return _state(requests(loop.on_state(ms * MS, None, q, qd, ms * MS)))[0]

    for ms in range(0, 400):
        step(ms, here)
    assert loop.mode == 'running'
    limit = np.radians(p['max_following_error_deg'])
    near = here.copy()
    near[3] += 0.8 * limit                       # within the limit: control goes on
    step(400, near)
    assert loop.supervisor.mode == 'running' and loop.following_faults == 0
    away = here.copy()
    away[3] += 1.2 * limit
    moving = np.full(n, 0.5)
    _stamp, tau = step(401, away, moving)
    assert loop.following_faults == 1 and loop.supervisor.mode == 'safe'
    np.testing.assert_allclose(tau, damping_torque(moving, p['safe_damping'],
                                                   p['effort_limit']))
    assert loop.diagnostics()['mode'] == 'SAFE TORQUE (following error)'
    hold = p['model_restart_after_s']
    ms = 401
    while (ms + 1 - 401) * 1e-3 < hold:
        ms += 1
        step(ms, away)
        assert loop.supervisor.mode == 'safe' and requests.take() is None, ms
    step(ms + 1, away)                           # the hold is over: restart from the leg
    request = requests.take()
    assert request is not None
    np.testing.assert_allclose(request[1], away)
    assert loop.following_faults == 1


def test_no_following_error_limit_when_it_is_zero(setup):
    config = load_config(overrides={'/**': {'scenario': 'simultaneous', 'lockstep': False},
                                    'joint_controller': {'max_following_error_deg': 0.0}})
    loop = _controller(False, setup, config)
    zero = np.zeros(loop.n)
    for ms in range(0, 400):
        if ms % 10 == 0:
            _model(loop.on_model(_tick(loop, ms * 1e-3)))
        pose = np.full(loop.n, 0.1 if ms < 300 else 1.0)
        _state(loop.on_state(ms * MS, None, pose, zero, ms * MS))
    assert loop.mode == 'running' and loop.following_faults == 0

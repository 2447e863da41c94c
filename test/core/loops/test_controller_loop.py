"""The joint controller's loop without ROS (core/loops/controller.py), driven directly with
chosen times: garbage, stale model ticks, gaps in the states (and the model's restart after
one), the e-stop, the resume ramp, the following-error fault and its latch, and the compiled
kernels all three loops load when built."""
from loop_helpers import _config
from loop_helpers import _controller
from loop_helpers import _loops
from loop_helpers import _model
from loop_helpers import _Requests
from loop_helpers import _state
from loop_helpers import _tick
from loop_helpers import MOTION
from loop_helpers import MS
from loop_helpers import REALISTIC
from loop_helpers import setup_fixture  # noqa: F401 (the `setup` fixture)
import numpy as np
import pytest

from exo_rmrctc.core.loops.controller import FOLLOWING_ERROR_LATCH_S
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.safety import health
from exo_rmrctc.core.safety.supervisor import damping_torque
from exo_rmrctc.io import topics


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


def _compiled_forms():
    """Every compiled kernel of the core, its rooms' included, with the number of
    argument-type forms loaded."""
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import exo_rmrctc.core as core
    forms = {}
    for info in pkgutil.walk_packages(core.__path__, 'exo_rmrctc.core.'):
        for obj in vars(importlib.import_module(info.name)).values():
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
    from exo_rmrctc.io import cdr_fixed
    config = _config(lockstep, velocity_filter_hz=200.0)     # the encoder's estimate too
    plant, ctrl, model = _loops(config, setup)
    n = plant.n
    states = cdr_fixed.JointStateCodec(plant.names)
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


class _Tracking:
    """A real-time controller loop fed chosen states, its model ticking every 10 ms at
    `pose` (rad, at rest); the restarts it asks for, taken one by one."""

    def __init__(self, setup, pose):
        self.config = _config(False)
        self.p = self.config['joint_controller']
        self.loop = _controller(False, setup, self.config)
        self.pose = pose
        self.requests = _Requests()

    def step(self, ms, q, qd=None, effort=None):
        """The command (n,) N m answering the state at ms (q, qd; effort: what the plant says
        it applied, None: not said)."""
        qd = np.zeros(self.loop.n) if qd is None else qd
        if ms % 10 == 0:
            _model(self.loop.on_model(_tick(self.loop, ms * 1e-3, pose=self.pose)))
        return _state(self.requests(self.loop.on_state(ms * MS, None, q, qd, ms * MS,
                                                       effort)))[0][1]

    def first_fault(self):
        """400 ms of states at the model's pose, then one 1.2 x max_following_error_deg away
        on hip abduction (within its range): the first following-error fault. Returns that
        pose."""
        away = self.pose.copy()
        away[0] += 1.2 * np.radians(self.p['max_following_error_deg'])
        for ms in range(0, 400):
            self.step(ms, self.pose)
        self.step(400, away)
        return away

    def resume(self, ms, q):
        """States at q from ms until control resumes after a restart that the model takes
        (its ticks then start at the pose asked for, clipped); the ms of the first one."""
        while self.loop.supervisor.mode != 'running':
            request = self.requests.take()
            if request is not None:
                self.pose = np.clip(request[1], self.loop.lower, self.loop.upper)
            self.step(ms, q)
            ms += 1
        return ms - 1


def test_a_second_following_error_fault_soon_after_resuming_latches_until_reset(setup):
    """The first fault re-arms (the safe torque, the model's restart, control again); a
    second within FOLLOWING_ERROR_LATCH_S of the first's safe period's end latches the
    safe torque until reset(), which the e-stop's ~/reset_estop calls."""
    run = _Tracking(setup, np.full(7, 0.1))
    loop, p = run.loop, run.p
    away = run.first_fault()
    assert loop.following_faults == 1 and not loop.fault_latched
    assert loop.status() == health.Status(health.ERROR, 'following-error fault')
    back = run.resume(401, away)                     # the hold, then the restart from there
    assert (back - 400) * 1e-3 >= p['model_restart_after_s'] and loop.restart.restarts == 1
    for ms in range(back + 1, back + 100):
        run.step(ms, away)
    assert loop.supervisor.mode == 'running'
    again = away.copy()
    again[0] += 1.2 * np.radians(p['max_following_error_deg'])
    moving = np.full(loop.n, 0.5)
    tau = run.step(back + 100, again, moving)         # the second fault: latched
    assert loop.following_faults == 2 and loop.fault_latched
    np.testing.assert_allclose(tau, damping_torque(moving, p['safe_damping'],
                                                   p['effort_limit']))
    status = loop.status()
    assert status.level == health.ERROR and 'following-error fault latched' in status.message
    assert f'{FOLLOWING_ERROR_LATCH_S:g} s' in status.message
    diag = loop.diagnostics()
    assert diag['mode'] == 'SAFE TORQUE (following error latched)'
    assert diag['following_error_latched'] is True
    # held far past the hold that re-arms a single fault, with no restart asked for
    for ms in range(back + 101, back + 101 + 3000):
        run.step(ms, again)
        assert loop.supervisor.mode == 'safe' and run.requests.take() is None, ms
    # the e-stop's reset clears it (refused while the e-stop is still pressed)
    loop.estop.on_message(True)
    assert not loop.reset()[0] and loop.fault_latched
    loop.estop.on_message(False)
    done, why = loop.reset()
    assert done and 'following-error fault latch reset' in why and not loop.fault_latched
    resumed = run.resume(back + 3101, again)        # a long safe period: the model restarts
    assert loop.restart.restarts == 2 and loop.following_faults == 2
    assert loop.status().level == health.OK and resumed > back + 3101


def test_following_error_faults_far_apart_each_re_arm(setup):
    run = _Tracking(setup, np.full(7, 0.1))
    loop, p = run.loop, run.p
    away = run.first_fault()
    back = run.resume(401, away)
    hold_end = 400 + int(p['model_restart_after_s'] * 1e3)
    late = hold_end + int(FOLLOWING_ERROR_LATCH_S * 1e3) + 10    # just past the window
    for ms in range(back + 1, late):
        run.step(ms, away)
    again = away.copy()
    again[0] += 1.2 * np.radians(p['max_following_error_deg'])
    run.step(late, again)
    assert loop.following_faults == 2 and not loop.fault_latched
    assert loop.status() == health.Status(health.ERROR, 'following-error fault')
    run.resume(late + 1, again)                       # re-armed: the restart, control again
    assert loop.supervisor.mode == 'running' and loop.restart.restarts == 2


def test_a_gap_in_the_states_restarts_the_model_from_the_measured_pose(setup):
    """States stop for 2 s while the model goes on: the state after the gap gets the safe
    torque and asks the model to restart where the leg is, instead of resuming against a
    model 2 s ahead (a following-error fault, and the torque's step at the resume)."""
    here = np.array([0.1, 0.1, 0.1, -0.1, 0.1, 0.1, 0.1])     # within the ranges of motion
    run = _Tracking(setup, here)
    loop, p = run.loop, run.p
    for ms in range(0, 400):
        run.step(ms, here)
    before = run.step(400, here)
    ahead = here.copy()
    ahead[1] += np.radians(20.0)                      # hip flexion, where the model went
    for ms in range(410, 2410, 10):                   # the model's ticks go on; no states
        run.pose = ahead
        _model(loop.on_model(_tick(loop, ms * 1e-3, pose=ahead)))
    gap = 2405
    tau = run.step(gap, here)
    np.testing.assert_allclose(tau, damping_torque(np.zeros(7), p['safe_damping'],
                                                   p['effort_limit']))
    request = run.requests.take()
    assert request is not None and request[0] == gap * MS
    np.testing.assert_allclose(request[1], here)
    assert loop.following_faults == 0 and loop.restart.under_way
    status = loop.status(gap * MS)
    assert status.level == health.ERROR and 'joint states lost (2.0 s)' in status.message
    assert 'model' not in status.message.split(';')[0]
    run.pose = here                                   # the model takes the restart
    commands = [tau]
    ms = gap
    while loop.supervisor.mode != 'running':
        ms += 1
        commands.append(run.step(ms, here))
    assert ms == 2410                                 # the restarted model's first tick
    commands += [run.step(k, here) for k in range(ms + 1, ms + 300)]
    assert loop.following_faults == 0 and loop.restart.restarts == 1
    assert np.abs(np.diff(commands, axis=0)).max() < 3.0
    np.testing.assert_allclose(commands[-1], before, atol=0.5)
    assert loop.status(ms * MS) == health.Status(health.OK, '')


def test_faults_while_the_plant_holds_the_leg_itself_do_not_latch(setup):
    """Where the states' effort shows that the plant applies its own safe torque, not this
    loop's commands (its heartbeat or command timeout holds the leg), the leg's leaving the
    model is the plant's doing: a second fault soon after the first re-arms, as one far
    apart does; with the effort one of the loop's commands, it latches."""
    def second_fault(plant_holds):
        run = _Tracking(setup, np.full(7, 0.1))
        loop, p = run.loop, run.p
        away = run.first_fault()
        back = run.resume(401, away)
        tau = None
        for ms in range(back + 1, back + 100):
            tau = run.step(ms, away)
        again = away.copy()
        again[0] += 1.2 * np.radians(p['max_following_error_deg'])
        # the plant's damping torque of a still leg, or the loop's own last command
        effort = np.zeros(loop.n) if plant_holds else tau
        run.step(back + 100, again, effort=effort)
        assert loop.following_faults == 2
        return loop.fault_latched

    assert not second_fault(plant_holds=True)
    assert second_fault(plant_holds=False)


def test_behind_a_broadcaster_a_driver_that_stopped_measuring_means_safe_mode(setup):
    # joint_state_broadcaster stamps each state with the controller_manager's update time
    # and topic-based hardware keeps its last state: the states stay fresh by their stamps
    # and equal, as a still leg's. With driver_liveness the driver's count of measurements
    # tells the two apart: unchanged for state_timeout_s, each state gets the safe torque
    # and the report names the driver's measurements, ERROR once gone for a second.
    config = load_config(overrides={'joint_controller': {'driver_liveness': True}})
    loop = _controller(False, setup, config)
    q, qd = np.full(loop.n, 0.1), np.full(loop.n, 0.2)
    safe = damping_torque(qd, config['joint_controller']['safe_damping'],
                          config['joint_controller']['effort_limit'])
    answers = []
    for k in range(0, 2000):
        if k % 10 == 0:
            _model(loop.on_model(_tick(loop, k * 1e-3)))
            if k < 300:                     # the driver measures, then freezes
                loop.on_driver_liveness(float(k), k * MS)
        command, reason = _state(loop.on_state(k * MS, None, q, qd, k * MS))
        assert reason is None
        answers.append(command[1])
    first_safe = next(k for k in range(300, 2000) if np.allclose(answers[k], safe))
    assert first_safe - 290 == pytest.approx(1e3 * config['joint_controller'][
        'state_timeout_s'], abs=1.0)
    assert all(not np.allclose(answers[k], safe) for k in range(100, 300))
    assert all(np.allclose(answers[k], safe) for k in range(first_safe, 2000))
    status = loop.status(2000 * MS)
    assert status.level == health.ERROR and "the driver's measurements lost" in status.message
    assert loop.diagnostics()['driver_frozen_states'] == 2000 - first_safe

"""Restarting the reference model from the measured pose (core/loops/restart.py), both
sides of the handshake: the model's rejoin, and the controller's request after a long safe
period, sent again when late, answered by the tick at the clipped pose."""
from loop_helpers import _config
from loop_helpers import _controller
from loop_helpers import _loops
from loop_helpers import _model
from loop_helpers import _RealTimeRun
from loop_helpers import _ref
from loop_helpers import _Requests
from loop_helpers import _sample
from loop_helpers import _state
from loop_helpers import _tick
from loop_helpers import MOTION
from loop_helpers import MS
from loop_helpers import setup_fixture  # noqa: F401 (the `setup` fixture)
import numpy as np
import pytest

from exo_rmrctc.core.loops.restart import RESTART_REPEAT_S
from exo_rmrctc.core.run_setup import build_setup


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


def test_back_to_track_from_gravity_compensation_keeps_the_leg_held_through_the_restart():
    """The leg held, then in gravity compensation sagging under a payload the model does not
    know: back to track the model restarts from the sagged pose, gravity compensation goes
    on holding the leg until the restarted model's first tick (not the damping safe torque,
    under which the leg fell), track blends in from the torque applied, and no
    following-error fault follows."""
    config = _config(False, payload_kg=4.0)
    setup = build_setup(config)
    run = _RealTimeRun(setup, config)
    ctrl = run.ctrl
    limit = np.asarray(config['joint_controller']['effort_limit'])
    ramp = config['joint_controller']['resume_ramp_s']
    run.step(1000)
    assert ctrl.request_mode('hold')[0]
    run.step(500)
    assert ctrl.request_mode('gravity_compensation')[0]
    run.step(1000)
    switch = run.k
    assert ctrl.request_mode('track')[0]
    states = []
    while ctrl.modes.name != 'track':
        run.step()
        states.append((run.k - 1, run.plant.plant.q.copy()))     # the state just answered
        assert run.k - switch < 100, 'the model never restarted'
    restarted = run.k - 1                        # the state of the restarted model's tick
    assert ctrl.restart.restarts == 1 and restarted > switch + 1
    # through the restart: gravity compensation at each state, live
    held = [tau for t, tau in run.commands if switch * 1e-3 <= t < restarted * 1e-3]
    gravity = [np.clip(setup.model.gravity(q), -limit, limit)
               for k, q in states if k < restarted]
    np.testing.assert_allclose(held, gravity, atol=1e-9)
    assert ctrl.supervisor.mode == 'running' and ctrl.supervisor.safe_entries == 0
    # track blends in from the torque applied: the first command is the one before
    _t, before = run.commands[-2]
    _t, first = run.commands[-1]
    np.testing.assert_allclose(first, before, atol=0.5)
    run.step(int(ramp * 1e3))
    assert run.steps(switch * 1e-3, restarted * 1e-3 + ramp).max() < 3.0
    run.step(2000)
    assert run.faults == 0 and ctrl.following_faults == 0
    late = run.plant.plant.q - ctrl.sample.q
    assert np.degrees(np.abs(late)).max() < 5.0

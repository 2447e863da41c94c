"""The plant's loop without ROS (core/loops/plant.py), driven directly with chosen times:
the e-stop in lockstep, the command timeout and its ramp, a stall."""
from loop_helpers import _config
from loop_helpers import _lockstep_run
from loop_helpers import _loops
from loop_helpers import MS
from loop_helpers import setup_fixture  # noqa: F401 (the `setup` fixture)
import numpy as np

from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.safety.supervisor import damping_torque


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

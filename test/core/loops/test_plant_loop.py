"""The plant's loop without ROS (core/loops/plant.py), driven directly with chosen times:
the e-stop in lockstep, the command timeout and its ramp, a stall, a command that waited
through a stall of the plant's process, and what the node's cycle around it logs (nothing).
"""
import threading
import time
import types

from loop_helpers import _config
from loop_helpers import _lockstep_run
from loop_helpers import _loops
from loop_helpers import MS
from loop_helpers import setup_fixture  # noqa: F401 (the `setup` fixture)
import numpy as np

from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.safety.health import ERROR
from exo_rmrctc.core.safety.health import OK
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


def _under_control(setup):
    """A real-time plant 100 ms under control at 1 kHz: (config, plant loop, the command,
    the last cycle's t s and k). The command pushes the hip's two heavy joints gently
    towards the middle of their ranges: the leg stays well inside them, where no torque is
    faded."""
    config = _config(False, start_paused=False)
    plant = _loops(config, setup)[0]
    guard = plant.guard
    command = np.zeros(plant.n)
    command[:2] = np.sign(0.5 * (guard.lower + guard.upper) - plant.plant.q)[:2]
    t, k = 0.0, 0
    for k in range(100):
        t = k * 1e-3
        assert plant.on_command(command, 0, t, None, t) == (None, None)
        plant.cycle(k * MS + 1, t, k)
    return config, plant, command, t, k


def test_a_command_stamped_after_a_stall_of_the_plant_does_not_act_over_it(setup):
    # the plant's own process stalls 2 s; the middleware's receiving thread stalled with it,
    # so the command that answered the last state before the stall reaches the loop stamped
    # after it, as if fresh. The stall's span is still a command timeout: the safe torque
    # over it, counted, then that command ramps in from the safe torque
    _, plant, command, t, k = _under_control(setup)
    guard = plant.guard
    law = guard.supervisor
    resumed = t + 2.0
    assert plant.on_command(command, 0, resumed, None, resumed) == (None, None)
    k += 2000
    plant.cycle(int(resumed * 1e9), resumed, k)
    assert plant.mode == 'safe' and guard.safe_why == 'command timeout'
    assert guard.watchdog.expirations == 1 and law.safe_entries == 1
    assert not np.allclose(plant.plant.applied, command)          # the safe torque's
    # the next cycle: that command, fed at its stamp, ramps in from the safe torque
    plant.cycle(int((resumed + 0.001) * 1e9), resumed + 0.001, k + 1)
    assert plant.mode == 'running' and guard.watchdog.expirations == 1
    assert 0.0 < np.abs(plant.plant.applied[:2]).max() < 1.0


def test_a_command_received_before_a_stall_is_stale_after_it(setup):
    # commands at 1 kHz; one received 0.5 ms after the last waits in the queue through a
    # 2 s stall of the plant's process and is taken at the cycle after it: refused, the
    # timeout counted, the safe torque held, then the ramp back once fresh commands come
    config, plant, command, t, k = _under_control(setup)
    guard = plant.guard
    law = guard.supervisor
    np.testing.assert_allclose(plant.plant.applied, command)
    assert plant.take_events() == ([], {})
    received, resumed = t + 0.0005, t + 2.0005
    late = np.full(plant.n, 40.0)
    assert plant.on_command(late, 0, resumed, None, received) == ('stale', None)
    np.testing.assert_array_equal(plant.command, command)           # not taken
    k += 2000
    plant.cycle(int(resumed * 1e9), resumed, k)
    assert plant.mode == 'safe' and guard.safe_why == 'command timeout'
    assert guard.watchdog.expirations == 1 and law.safe_entries == 1
    assert guard.watchdog.last == t                                 # not fed by it
    # held: the next cycle, still without a fresh command, is the damping law
    qd = plant.plant.qd.copy()
    plant.cycle(int((resumed + 0.001) * 1e9), resumed + 0.001, k + 1)
    np.testing.assert_allclose(plant.plant.applied,
                               damping_torque(qd, law.damping, law.effort_limit), atol=1e-12)
    # fresh commands ramp in from the safe torque over resume_ramp_s
    ramp_s = config['plant_simulator']['resume_ramp_s']
    first = resumed + 0.002
    for i in range(int(round(ramp_s * 1e3)) + 2):
        t = first + i * 1e-3
        qd = plant.plant.qd.copy()
        assert plant.on_command(command, 0, t, None, t - 0.0005) == (None, None)
        plant.cycle(int(t * 1e9), t, k + 2 + i)
        safe = damping_torque(qd, law.damping, law.effort_limit)
        alpha = min(1.0, i * 1e-3 / ramp_s)
        np.testing.assert_allclose(plant.plant.applied, alpha * command + (1 - alpha) * safe,
                                   atol=1e-9, err_msg=f'{i} ms into the ramp')
    assert plant.mode == 'running' and guard.watchdog.expirations == 1
    diag = plant.diagnostics(t)
    assert diag['command_timeouts'] == 1 and diag['commands_stale'] == 1
    # the loop recorded what happened, for the node to log from another thread
    assert plant.take_events() == ([(resumed, 'safe', 'command timeout'),
                                    (first, 'running', '')], {'stale': 1})
    # the next report, after the ramp, names the commands by the age of the last one
    status = plant.status(t)
    assert status.level == ERROR, status
    assert status.message == 'commands lost (2.0 s) since the last report'
    assert plant.status(t + 0.001).level == OK


def test_lockstep_commands_are_never_stale(setup):
    config = _config(True)
    plant = _loops(config, build_setup(config))[0]
    assert not plant.watched
    assert plant.on_command(np.zeros(plant.n), 0, 10.0, None, 0.0) == (None, None)
    assert plant.guard.stale == 0


def test_the_nodes_cycle_logs_nothing_its_executor_logs_what_the_loop_recorded(setup):
    # plant_simulator's own cycle and log_events around a PlantLoop, with stubs for the
    # node's subscriptions, publishers and loggers: the cycle runs in a thread of its own,
    # as the deadline loop does; every log call is recorded with the thread that made it
    from exo_rmrctc.io import topics
    from exo_rmrctc.nodes.plant_simulator import PlantSimulator
    config = _config(False, start_paused=False)
    loop = _loops(config, setup)[0]
    calls = []

    class Logger:
        def __getattr__(self, level):
            return lambda *args, **_: calls.append((threading.current_thread().name, level,
                                                    args[-1]))

    class Source:
        def __init__(self, *taken):
            self.queue = list(taken)

        def take(self):
            return self.queue.pop(0) if self.queue else None

    command_codec = topics.by_name(topics.COMMANDS).codec(loop.n)
    now_ns = time.time_ns()
    node = types.SimpleNamespace(
        loop=loop, warn=Logger(), get_logger=Logger, command_codec=command_codec,
        joint_command_codec=topics.joint_command_codec(loop.names),
        state_codec=topics.joint_state_codec(loop.names),
        friction_codec=topics.by_name(topics.FRICTION).codec(loop.n),
        state_pub=types.SimpleNamespace(publish=lambda data: None),
        friction_pub=types.SimpleNamespace(publish=lambda data: None),
        joint_commands_in=Source(), liveness_in=Source(), behind=False,
        measurements=0, liveness_ratio=10, measured_pub=types.SimpleNamespace(
            publish=lambda data: None),
        # a command that waited 2 s in the queue, and garbage: no valid command at all
        commands_in=Source((command_codec.encode(np.full(loop.n, 40.0)),
                            {'received_timestamp': now_ns - 2_000_000_000}),
                           (b'\x00\x01', {'received_timestamp': now_ns})))
    for name in ('on_command', 'on_joint_command', 'on_liveness', 'publish_state',
                 'publish_friction'):
        setattr(node, name, getattr(PlantSimulator, name).__get__(node))
    cycles = threading.Thread(target=PlantSimulator.cycle, args=(node, 0),
                              name='plant cycles')
    cycles.start()
    cycles.join()
    assert loop.mode == 'safe' and loop.guard.stale == 1 and loop.guard.rejects.total == 1
    assert calls == []                                  # the fault path logged nothing
    PlantSimulator.log_events(node)
    here = threading.current_thread().name
    assert calls == [(here, 'warning', 'actuators: safe (command timeout)'),
                     (here, 'warning', 'command rejected: stale'),
                     (here, 'warning', 'command rejected: malformed')]

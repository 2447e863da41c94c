"""What the loop tests share (test/core/loops/test_*_loop.py, test_schedule.py,
test_restart.py): the loops of a configuration, built without ROS, and the inputs they take
as the nodes decode them. A module of its own, imported by plain name (as
test/core/model/poses.py is), not a conftest: see poses.py for why. The `setup` fixture is
imported into each test module that uses it, where pytest finds it."""
import numpy as np
import pytest

from exo_rmrctc.config import packaged
from exo_rmrctc.core.loops.controller import ControllerLoop
from exo_rmrctc.core.loops.model import ModelLoop
from exo_rmrctc.core.loops.plant import PlantLoop
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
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
                                          'velocity_filter_hz': [velocity_filter_hz] * 7},
                                  'plant_simulator': plant})


@pytest.fixture(scope='module', name='setup')
def setup_fixture():
    """The setup of the default configuration, in real time."""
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


class _RealTimeRun:
    """The plant, controller and model loops of a real-time configuration on a simulated
    clock: one plant cycle and one state per period (none while states=False: a gap), the
    reference at the model's rate, each command applied from the plant's next cycle, each
    model restart the controller asks for handed to the model. commands: (t s, (n,) N m) of
    every command; faults: following-error faults."""

    def __init__(self, setup, config=None):
        config = config or _config(False)
        self.config, self.setup = config, setup
        self.plant, self.ctrl, self.model = _loops(config, setup)
        self.plant.start()
        self.k = 0
        self.commands = []
        self.faults = 0

    def step(self, count=1, states=True):
        for _ in range(count):
            t_ns = self.k * MS
            self.plant.cycle(t_ns, t_ns * 1e-9, self.k)
            if self.k % 10 == 0:
                ref = _ref(t_ns * 1e-9, *self.setup.trajectory.sample_at(t_ns * 1e-9))
                for tick_ns, s in self.model.on_reference(ref, t_ns * 1e-9)[0]:
                    self._take(self.ctrl.on_model(_tick_of(tick_ns, s)))
            if states:
                self._take(self.ctrl.on_state(t_ns, None, *self.plant.measured(), t_ns))
            self.k += 1

    def _take(self, out):
        if out.restart is not None:
            stamp_ns, q, qd, _repeat = out.restart
            self.model.on_restart(_sample(stamp_ns * 1e-9, q, qd, names=MOTION[:2]))
        self.faults += out.faults
        for stamp_ns, tau in out.commands:
            self.commands.append((stamp_ns * 1e-9, tau))
            self.plant.on_command(tau, 0, stamp_ns * 1e-9)

    def steps(self, start_s, end_s=np.inf):
        """The largest change (n,) N m between consecutive commands from start_s to end_s."""
        t = np.array([c[0] for c in self.commands])
        tau = np.array([c[1] for c in self.commands])
        inside = (t >= start_s) & (t <= end_s)
        return np.abs(np.diff(tau[inside], axis=0)).max(axis=0)

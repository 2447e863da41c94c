"""The offline simulator: controller and plant in one deterministic loop, no ROS.

The loop is the node graph's lockstep schedule, step for step: at base step k the plant's
state at t_k is measured, the controller computes the command (the reference model ticks first
on every model_ratio-th step), and the plant integrates over [t_k, t_k+1] with that command
held. The ROS 2 graph in lockstep mode reproduces this exactly.
"""
import time

from numba import njit
import numpy as np

from exo_rmrctc.core.control.joint import controller_kernel
from exo_rmrctc.core.control.joint import ControllerArgs
from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.control.reference import model_tick_kernel
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.plants.builtin import end_stop_kernel
from exo_rmrctc.core.plants.builtin import Plant
from exo_rmrctc.core.plants.builtin import plant_step_kernel
from exo_rmrctc.core.plants.engines import make_plant
from exo_rmrctc.core.plants.sensors import delay_kernel
from exo_rmrctc.core.plants.sensors import measure_kernel
from exo_rmrctc.core.records import define
from exo_rmrctc.core.result import RunResult
from exo_rmrctc.core.run_setup import conditions_meta
from exo_rmrctc.core.run_setup import encoder

__all__ = ['simulate']

# what an offline run's errors are measured on (meta plant_state; a graph's bag holds what its
# plant published, io/run_bag.PLANT_STATE_READ)
PLANT_STATE_TRUE = "the plant's true state"


Record = define(globals(), 'Record', (
    'q', 'qd', 'cmd', 'friction', 'applied', 'q_model', 'qd_model', 'tau_model', 'qdd_model'),
    'The rows of a RunResult that the compiled loop fills.')


@njit(cache=True)
def _new_record(*fields):
    """A Record, built in compiled code: numba's cache keeps this constructor, where the
    record's own would compile again in every process."""
    return Record(*fields)


@njit(cache=True)
def _run_kernel(t, q_ref, qd_ref, qdd_ref, ratio, hold, model, ctrl, exact, sensor, ring,
                plant, h, rec):
    """simulate()'s loop, compiled, for a joint law that controller_kernel steps: every base
    step measures, ticks the reference model (its ModelArgs) on every ratio-th step, steps the
    joint law (its ControllerArgs), the CommandDelay (its ring; fixed) and the Plant
    (PlantArgs), each by the kernel its class steps with, and fills the result's rows
    (Record). Returns the most plant substeps of a step."""
    q, v = plant.q, plant.v
    out = ctrl.out
    n = q.shape[0]
    q_read = np.empty(n)
    v_read = np.empty(n)
    acting = np.empty(n)
    mq = np.empty(n)
    mqd = np.empty(n)
    mqdd = np.empty(n)
    tau_m = np.empty(n)
    mass = np.zeros((n, n))
    sample_t = t[0]
    most = 0
    for k in range(t.shape[0]):
        if k % ratio == 0:
            sample_t = t[k]
            mq[:] = model.q
            mqd[:] = model.qd
            model_tick_kernel(q_ref[k], qd_ref[k], qdd_ref[k], model, mqdd, tau_m, mass)
            rec.tau_model[k:k + ratio] = tau_m
            rec.qdd_model[k:k + ratio] = mqdd
        if exact:
            q_read[:] = q
            v_read[:] = v
        else:
            measure_kernel(q, v, sensor, q_read, v_read)
        since_tick = 0.0 if hold else t[k] - sample_t
        controller_kernel(since_tick, mq, mqd, mqdd, tau_m, mass, q_read, v_read, ctrl)
        rec.q[k, :] = q
        rec.qd[k, :] = v
        rec.cmd[k, :] = out[0]
        rec.q_model[k, :] = out[1]
        rec.qd_model[k, :] = out[2]
        delay_kernel(ring, k, out[0], acting)
        if plant.end_stops:
            end_stop_kernel(plant, h)
        substeps = plant_step_kernel(plant, acting, h)
        rec.friction[k, :] = plant.friction_out
        rec.applied[k, :] = plant.applied
        most = max(most, substeps)
    return most


def simulate(setup, controller=None, hold_model=False, duration=None,
             reference_plant_steps=0, compiled=True):
    """Run one controller on the plant over the trajectory; returns a RunResult.

    controller : a name of core.control.laws (None: the configuration's `controller`).
    hold_model : hold the model tick's values between ticks (for comparison).
    duration : s, default the trajectory's.
    reference_plant_steps : > 0 replaces the implicit plant by fine RK4 (validation only).
    compiled : run the loop compiled where it can (a joint law stepped by controller_kernel,
        a fixed delay and the built-in implicit plant): the same kernels in the same order as
        the objects' own steps, so the same result to the last bit, without a Python call
        per step (bench/bench_simulate.py measures both). False steps each object from Python
        and also times the controller's own work (meta controller_seconds_per_sim_second).
    """
    name = setup.config['/**']['controller'] if controller is None else controller
    run = _OfflineRun(setup, by_name(name), hold_model, duration, reference_plant_steps)
    compiled = compiled and run.compilable
    wall_start_ns = time.time_ns()
    spent = run.compiled() if compiled else run.stepped()
    run.res.meta.update(run.meta(spent, wall_start_ns))
    return run.res


class _OfflineRun:
    """One simulate() call: the trajectory sampled on the base grid, the result to fill, the
    plant, sensor, command delay and the controller's two loops, built from the setup."""

    def __init__(self, setup, controller, hold_model, duration, reference_plant_steps):
        self.setup, self.kind, self.hold = setup, controller, bool(hold_model)
        cfg = setup.config
        self.dt = dt = setup.rates.base_period
        self.duration = setup.trajectory.duration if duration is None else float(duration)
        self.n = int(round(self.duration / dt)) + 1
        # the base grid as the graph stamps it, in integer ns: k * dt rounds differently at
        # a quarter of the steps, and the loops amplify an ulp into 1e-8 rad in half a second
        self.t = (np.arange(self.n) * int(round(dt * 1e9))) * 1e-9
        self.ref = setup.trajectory.sample(self.t)
        self.res = RunResult.allocate(self.t, JOINT_NAMES)
        self.res.q_ref[:], self.res.qd_ref[:], self.res.qdd_ref[:] = self.ref
        plant_cfg = cfg['plant_simulator']
        if reference_plant_steps:      # the built-in plant's accuracy reference
            self.plant = Plant(setup.plant_model, setup.plant_friction, dt,
                               plant_cfg['effort_limit'], plant_cfg['substeps_min'],
                               reference_steps=reference_plant_steps,
                               end_stops=plant_cfg['end_stops'])
        else:
            self.plant = make_plant(plant_cfg['engine'], setup.plant_model,
                                    setup.plant_friction, dt, plant_cfg)
        self.plant.reset(self.ref[0][0], self.ref[1][0])
        self.sensor = encoder(cfg)
        self.sensor.reset(self.plant.q, self.plant.qd)
        self.delay = setup.command_delay()
        self.ratio = controller.model_ratio(cfg['/**'])
        self.model = controller.reference_model(setup.model, cfg['model_node'],
                                                self.ratio * dt, controller.needs_mass)
        self.model.reset(self.ref[0][0], self.ref[1][0], self.t[0])
        self.joint = controller.joint_controller(cfg['joint_controller'], setup.friction,
                                                 setup.model)
        if self.hold:
            self.joint.hold = True
        # the compiled loop calls controller_kernel, the built-in implicit plant's kernels and
        # a fixed delay's: a law with another record (or none) is stepped from Python
        self.compilable = (isinstance(self.joint.kernel_args, ControllerArgs)
                           and self.delay.fixed and isinstance(self.plant, Plant)
                           and not reference_plant_steps)
        self.substeps = 0

    def compiled(self):
        """The whole run in _run_kernel; returns None (its parts cannot be timed)."""
        res = self.res
        rec = _new_record(res.q, res.qd, res.tau_cmd, res.tau_friction, res.tau_applied,
                          res.q_model, res.qd_model, res.tau_model, res.qdd_model)
        self.substeps = _run_kernel(self.t, *self.ref, self.ratio, self.hold, self.model.args,
                                    self.joint.kernel_args, self.sensor.exact,
                                    self.sensor.args, self.delay.ring_for(N_JOINTS),
                                    self.plant.args, self.dt, rec)
        self.model.ticks += (self.n + self.ratio - 1) // self.ratio
        self.delay.k += self.n
        return None

    def stepped(self):
        """The run stepped from Python, object by object; returns the controller's own wall
        time (s)."""
        res, plant, sensor, (q_ref, qd_ref, qdd_ref) = self.res, self.plant, self.sensor, \
            self.ref
        no_delay = self.delay.max_delay == 0
        clock = time.perf_counter
        spent = 0.0
        for k in range(self.n):
            q_meas, qd_meas = (plant.q, plant.qd) if sensor.exact else \
                sensor.measure(plant.q, plant.qd)
            c0 = clock()
            if k % self.ratio == 0:
                sample = self.model.step(q_ref[k], qd_ref[k], qdd_ref[k])
                sample.t = self.t[k]            # its tick's stamp on the grid
                res.tau_model[k:k + self.ratio] = sample.tau
                res.qdd_model[k:k + self.ratio] = sample.qdd
            tau = self.joint.step(self.t[k], sample, q_meas, qd_meas)
            res.q_model[k] = self.joint.model_position
            res.qd_model[k] = self.joint.model_velocity
            spent += clock() - c0
            res.q[k] = plant.q
            res.qd[k] = plant.qd
            res.tau_cmd[k] = tau
            res.tau_friction[k] = plant.step(tau if no_delay else self.delay.step(tau))
            res.tau_applied[k] = plant.applied
            self.substeps = max(self.substeps, plant.substeps)
        return spent

    def meta(self, spent, wall_start_ns):
        """The run's meta: what ran, on what, under which conditions, at what cost."""
        duration = self.duration
        model_calls = (self.n + self.ratio - 1) // self.ratio
        return {
            **conditions_meta(self.setup, self.kind.name), 'duration_s': duration,
            'controller_seconds_per_sim_second': (None if spent is None else spent / duration
                                                  if duration > 0 else 0.0),
            'dynamics_evaluations_per_sim_second': model_calls / duration if duration else 0.0,
            'plant_engine': self.plant.name,
            'plant_max_substeps': self.substeps, 'hold_model': self.hold,
            'observer_hz': None, 'learnt_friction_scale': None, **self.joint.figures(),
            'wall_start_ns': wall_start_ns, 'plant_state': PLANT_STATE_TRUE,
        }

"""The offline simulator: controller and plant in one deterministic loop, no ROS.

The loop is the node graph's lockstep schedule, step for step: at base step k the plant's
state at t_k is measured, the controller computes the command (the reference model ticks first
on every model_ratio-th step), and the plant integrates over [t_k, t_k+1] with that command
held. The ROS 2 graph in lockstep mode reproduces this exactly.
"""
import collections
import time

from numba import njit
import numpy as np

from exo_rmrctc.core.controllers import ComputedTorque
from exo_rmrctc.core.controllers import controller_kernel
from exo_rmrctc.core.controllers import JointController
from exo_rmrctc.core.controllers import model_tick_kernel
from exo_rmrctc.core.controllers import ReferenceModel
from exo_rmrctc.core.hardware import delay_kernel
from exo_rmrctc.core.hardware import measure_kernel
from exo_rmrctc.core.kinematics import JOINT_NAMES
from exo_rmrctc.core.kinematics import N_JOINTS
from exo_rmrctc.core.plant import end_stop_kernel
from exo_rmrctc.core.plant import Plant
from exo_rmrctc.core.plant import plant_step_kernel
from exo_rmrctc.core.result import RunResult
from exo_rmrctc.core.setup import encoder

__all__ = ['simulate', 'CONTROLLERS']

CONTROLLERS = ('rmrctc', 'mrctc', 'ctc')


# The rows of a RunResult the compiled loop fills.
Record = collections.namedtuple('Record', 'q qd cmd friction applied q_model qd_model tau_model '
                                'qdd_model')


@njit(cache=True)
def _run_kernel(t, q_ref, qd_ref, qdd_ref, ratio, hold, model, t0, ctrl, exact, sensor, ring,
                plant, h, rec):
    """simulate()'s loop for RMRCTC and MRCTC, compiled: every base step measures, ticks the
    reference model (its ModelArgs, from t0) on every ratio-th step, steps the
    JointController (ControllerArgs), the CommandDelay (its ring; fixed) and the Plant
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
    sample_t = t0
    most = 0
    for k in range(t.shape[0]):
        if k % ratio == 0:
            sample_t = t0 + (k // ratio) * model.period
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


def simulate(setup, controller='rmrctc', hold_model=False, duration=None,
             reference_plant_steps=0, compiled=True):
    """Run one controller on the plant over the trajectory; returns a RunResult.

    controller : 'rmrctc' (Eq 54: model without V at the model rate, PID + tau_f at the base
        rate), 'mrctc' (model with V at the base rate, PID without tau_f) or 'ctc'.
    hold_model : RMRCTC only, hold the model tick's values between ticks (for comparison).
    duration : s, default the trajectory's.
    reference_plant_steps : > 0 replaces the implicit plant by fine RK4 (validation only).
    compiled : run the loop compiled (RMRCTC and MRCTC with a fixed delay and the implicit
        plant): the same kernels in the same order as the objects' own steps, so the same
        result to the last bit, about three times as fast. False steps each object from Python and
        also times the controller's own work (meta controller_seconds_per_sim_second).
    """
    if controller not in CONTROLLERS:
        raise ValueError(f'controller must be one of {CONTROLLERS} (controller: {controller!r})')
    cfg = setup.config
    dt = setup.rates.base_period
    duration = setup.trajectory.duration if duration is None else float(duration)
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    q_ref, qd_ref, qdd_ref = setup.trajectory.sample(t)
    res = RunResult.allocate(t, JOINT_NAMES)
    res.q_ref[:], res.qd_ref[:], res.qdd_ref[:] = q_ref, qd_ref, qdd_ref
    plant_cfg, sim_cfg = cfg['plant_simulator'], cfg['simulator']
    plant = Plant(setup.plant_model, setup.plant_friction, dt, plant_cfg['effort_limit'],
                  plant_cfg['substeps_min'], reference_steps=reference_plant_steps)
    plant.reset(q_ref[0], qd_ref[0])
    sensor = encoder(cfg)
    sensor.reset(plant.q, plant.qd)
    delay = setup.command_delay()
    exact_sensor, no_delay = sensor.exact, delay.max_delay == 0
    jc_cfg = cfg['joint_controller']
    ratio = setup.rates.model_ratio if controller == 'rmrctc' else 1
    if controller == 'ctc':
        ctc = ComputedTorque(setup.model, cfg['ctc']['kp'], cfg['ctc']['kv'],
                             jc_cfg['effort_limit'])
    else:
        mcfg = cfg['model_node']
        weighted = jc_cfg['pid_inertia'] == 'model'
        ref_model = ReferenceModel(setup.model, mcfg['kp'], mcfg['kv'], ratio * dt,
                                   include_coriolis=(controller == 'mrctc'
                                                     or mcfg['include_coriolis']),
                                   with_mass=weighted or jc_cfg['observer_hz'] > 0)
        ref_model.reset(q_ref[0], qd_ref[0], t[0])
        use_ff = controller == 'rmrctc' and jc_cfg['friction_feedforward']
        joint = JointController(jc_cfg['kp'], jc_cfg['ki'], jc_cfg['kv'], jc_cfg['effort_limit'],
                                dt, friction=setup.friction if use_ff else None,
                                hold=hold_model, inertia_weighted=weighted,
                                observer_hz=jc_cfg['observer_hz'])
    compiled = (compiled and controller != 'ctc' and delay.fixed
                and not reference_plant_steps)
    spent = 0.0
    substeps = 0
    wall_start_ns = time.time_ns()
    clock = time.perf_counter
    if compiled:
        rec = Record(res.q, res.qd, res.tau_cmd, res.tau_friction, res.tau_applied,
                     res.q_model, res.qd_model, res.tau_model, res.qdd_model)
        substeps = _run_kernel(t, q_ref, qd_ref, qdd_ref, ratio, bool(hold_model),
                               ref_model.args, ref_model.t0, joint.args, exact_sensor,
                               sensor.args, delay.ring_for(N_JOINTS), plant.args, dt, rec)
        ref_model.ticks += (n + ratio - 1) // ratio
        delay.k += n
    else:
        for k in range(n):
            q_meas, qd_meas = (plant.q, plant.qd) if exact_sensor else sensor.measure(plant.q,
                                                                                     plant.qd)
            c0 = clock()
            if controller == 'ctc':
                tau = ctc.step(q_ref[k], qd_ref[k], qdd_ref[k], q_meas, qd_meas)
            else:
                if k % ratio == 0:
                    sample = ref_model.step(q_ref[k], qd_ref[k], qdd_ref[k])
                    res.tau_model[k:k + ratio] = sample.tau
                    res.qdd_model[k:k + ratio] = sample.qdd
                tau = joint.step(t[k], sample, q_meas, qd_meas)
                res.q_model[k] = joint.model_position
                res.qd_model[k] = joint.model_velocity
            spent += clock() - c0
            res.q[k] = plant.q
            res.qd[k] = plant.qd
            res.tau_cmd[k] = tau
            res.tau_friction[k] = plant.step(tau if no_delay else delay.step(tau))
            res.tau_applied[k] = plant.applied
            substeps = max(substeps, plant.substeps)
    model_calls = (n + ratio - 1) // ratio if controller != 'ctc' else n
    res.meta.update({
        'scenario': cfg['/**']['scenario'], 'controller': controller,
        'duration_s': duration, 'base_period_s': dt,
        'model_period_s': ratio * dt if controller != 'ctc' else dt,
        'controller_seconds_per_sim_second': (None if compiled else spent / duration
                                              if duration > 0 else 0.0),
        'dynamics_evaluations_per_sim_second': model_calls / duration if duration else 0.0,
        'plant_max_substeps': substeps, 'hold_model': bool(hold_model),
        'model_subject': setup.model.subject.label,
        'plant_subject': setup.plant_model.subject.label,
        'friction_omega_brk': float(setup.friction.breakaway_velocity[0]),
        'plant_friction_omega_brk': float(setup.plant_friction.breakaway_velocity[0]),
        'plant_friction_scale': plant_cfg['friction_scale'],
        'plant_omega_brk_scale': plant_cfg['omega_brk_scale'],
        'delay_periods': (f'from {sim_cfg["delay_from"]}' if sim_cfg['delay_from']
                          else sim_cfg['delay_periods']),
        'encoder_bits': plant_cfg['encoder_bits'],
        'pid_inertia': jc_cfg['pid_inertia'], 'observer_hz': jc_cfg['observer_hz'],
        'velocity_filter_hz': plant_cfg['velocity_filter_hz'],
        'friction_peak_torque_nm': (setup.friction.coulomb
                                    / cfg['/**']['friction_coulomb_ratio']).tolist()
        if cfg['/**']['friction_coulomb_ratio'] > 0 else None,
        'config_source': cfg.source, 'wall_start_ns': wall_start_ns,
    })
    return res

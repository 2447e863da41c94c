"""From a configuration to the objects a run is made of: the trajectory, the controller's
model and friction estimate, the plant's subject and friction, the rates, the sensors and
the command delay. The offline simulator, the nodes and the studies build from here."""
from dataclasses import dataclass

import numpy as np

from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.loops.timing import Rates
from exo_rmrctc.core.model import rigid_body
from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.model.friction import FrictionModel
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.plants.sensors import CommandDelay
from exo_rmrctc.core.plants.sensors import Encoder
from exo_rmrctc.core.trajectory import load_csv
from exo_rmrctc.core.trajectory import scenario

__all__ = ['Setup', 'build_setup', 'conditions_meta', 'plant_description', 'peak_torques',
           'trajectory_from', 'model_subject', 'plant_subject', 'command_delay', 'encoder']


def trajectory_from(shared):
    """The reference trajectory named by the shared (/**) parameters."""
    if shared['scenario'] == 'csv':
        if not shared['csv_path']:
            raise ValueError("parameter csv_path: required when scenario is 'csv' (csv_path: '')")
        return load_csv(shared['csv_path'])
    return scenario(shared['scenario'], amplitude_deg=shared['amplitude_deg'],
                    period=shared['period_s'], cycles=shared['cycles'])


def model_subject(shared):
    """The person the controller's model is of (its payload, model_payload_kg, apart)."""
    if shared['model_subject'] == 'paper':
        return Subject.paper()
    return Subject.from_weight_height(weight_lb=shared['model_weight_lb'],
                                      height_in=shared['model_height_in'])


def plant_subject(plant_params):
    kind = plant_params['plant_subject']
    if kind == 'model':
        subject = model_subject(plant_params)
    elif kind == 'paper':
        subject = Subject.paper()
    else:
        subject = Subject.from_weight_height(weight_lb=plant_params['plant_weight_lb'],
                                             height_in=plant_params['plant_height_in'])
    return subject.with_payload(plant_params['payload_kg'])


def peak_torques(model, trajectory, dt=0.01):
    """Peak |tau| per joint (N m) the model needs on the trajectory (Table 5's T_peak)."""
    t = np.arange(0.0, trajectory.duration + 0.5 * dt, dt)
    q, qd, qdd = trajectory.sample(t)
    tau = np.empty(N_JOINTS)
    peak = np.zeros(N_JOINTS)
    for k in range(len(t)):
        rigid_body.inverse_dynamics(model.params, q[k], qd[k], qdd[k], 1.0, tau)
        np.maximum(peak, np.abs(tau), out=peak)
    return peak


def joint_friction(person, trajectory, shared):
    """The FrictionModel of the joints of a person's leg (a LowerLimbModel without payload) on
    a trajectory, by the /** section's friction parameters: Table 5's rule on the peak
    torques the person needs (or friction_peak_torque_nm)."""
    peak = np.asarray(shared['friction_peak_torque_nm'], dtype=float)
    if peak.size == 0:
        # the joints' friction follows the torques the person needs, not what the foot carries
        peak = peak_torques(person, trajectory)
    return FrictionModel.from_peak_torque(
        peak, breakaway_velocity=shared['friction_omega_brk'],
        viscous=shared['friction_viscous'], coulomb_ratio=shared['friction_coulomb_ratio'],
        breakaway_ratio=shared['friction_breakaway_ratio'])


@dataclass
class Setup:
    """Everything one run needs, resolved from a configuration."""

    config: object
    trajectory: object
    model: LowerLimbModel          # the controller's model
    plant_model: LowerLimbModel    # the plant's (possibly other subject, payload)
    friction: FrictionModel        # the controller's friction estimate (tau_f)
    plant_friction: FrictionModel
    rates: Rates
    delays: np.ndarray = None      # periods: a real-time run's command delays to replay, or None

    def command_delay(self):
        """A fresh CommandDelay for one run of this setup."""
        return command_delay(self.config, self.delays)


def build_setup(config=None, delays=None):
    """Resolve a Config (None: the defaults) into models, friction and trajectory.

    delays : base periods, the command delays of a real-time run, one per period, which the
        configuration's simulator.delay_from names (exo_rmrctc.config.load_setup reads them
        from that bag): core does not read files of the graph."""
    config = load_config() if config is None else config
    if config['simulator']['delay_from'] and delays is None:
        raise ValueError(f"parameter delay_from: its bag's delays must be given "
                         f"(exo_rmrctc.config.load_setup reads them) (delay_from: "
                         f"{config['simulator']['delay_from']!r})")
    shared = config['/**']
    if list(shared['joints']) != list(JOINT_NAMES):
        raise ValueError(f'parameter joints: must be {list(JOINT_NAMES)} '
                         f'(joints: {shared["joints"]})')
    trajectory = trajectory_from(shared)
    person = LowerLimbModel(model_subject(shared))
    model = LowerLimbModel(person.subject.with_payload(shared['model_payload_kg']))
    friction = joint_friction(person, trajectory, shared)
    plant = config['plant_simulator']
    rates = Rates(base_period=shared['base_period_s'], model_ratio=shared['model_rate_ratio'])
    plant_friction = friction.scaled(plant['friction_scale'])
    if plant['omega_brk_scale'] != 1.0:
        plant_friction = plant_friction.with_breakaway_velocity(
            friction.breakaway_velocity * plant['omega_brk_scale'])
    return Setup(config, trajectory, model, LowerLimbModel(plant_subject(plant)), friction,
                 plant_friction, rates,
                 None if delays is None else np.asarray(delays, dtype=int))


def command_delay(config, delays=None):
    """The CommandDelay of a configuration: its plant's delay_periods, or, given the command
    delays (periods) a real-time run measured, those replayed in order with delay_periods on
    top (the graph's plant adds them to the host's delay)."""
    plant = config['plant_simulator']
    if delays is None:
        return CommandDelay(plant['delay_periods'])
    return CommandDelay(np.asarray(delays, dtype=int) + plant['delay_periods'])


def encoder(config):
    """The plant's Encoder (its encoder_bits and velocity_filter_hz)."""
    p = config['plant_simulator']
    return Encoder(p['encoder_bits'], p['velocity_filter_hz'], p['base_period_s'])


def plant_description(setup):
    """The plant's URDF (its subject, its actuator limits, its joints' friction): what
    /robot_description carries."""
    return setup.plant_model.to_urdf(effort_limit=setup.config['plant_simulator']['effort_limit'],
                                      friction=setup.plant_friction)


def conditions_meta(setup, controller=None):
    """What a run of the setup runs, as its summary's meta holds it, offline and in the graph
    alike: the scenario, the controller (None: the configuration's), the rates, the
    subjects, the friction, the command delay, the sensors and the parameter files."""
    cfg = setup.config
    shared, plant, sim = cfg['/**'], cfg['plant_simulator'], cfg['simulator']
    law = by_name(controller or shared['controller'])
    coulomb_ratio = shared['friction_coulomb_ratio']
    base = setup.rates.base_period
    return {
        'scenario': shared['scenario'], 'controller': law.name,
        'base_period_s': base, 'model_period_s': law.model_ratio(shared) * base,
        'plant_engine': plant['engine'],
        'model_subject': setup.model.subject.label,
        'plant_subject': setup.plant_model.subject.label,
        'friction_omega_brk': float(setup.friction.breakaway_velocity[0]),
        'plant_friction_omega_brk': float(setup.plant_friction.breakaway_velocity[0]),
        'plant_friction_scale': plant['friction_scale'],
        'plant_omega_brk_scale': plant['omega_brk_scale'],
        'delay_periods': (f'from {sim["delay_from"]}' if sim['delay_from']
                          else plant['delay_periods']),
        'encoder_bits': plant['encoder_bits'],
        'model_payload_kg': shared['model_payload_kg'],
        'velocity_filter_hz': plant['velocity_filter_hz'],
        'friction_peak_torque_nm': ((setup.friction.coulomb / coulomb_ratio).tolist()
                                    if coulomb_ratio > 0 else None),
        'config_source': cfg.source,
    }

"""The control laws a run chooses by name (the shared ``controller`` parameter): what the
reference model computes and how often, and what the joint controller does with it.

One table serves the offline simulator, the model node, the joint controller, the gain
report and the command line, so that a name means the same loops everywhere
(docs/results.md measures each). Each row names its joint law, a class of the JointLaw
interface (core/control/law.py), and declares the joint_controller parameters only it reads
(its gains; core/params.py collects them into the table). A variant of a law is a row over
its flags; a new law is its class in core/control/ and its row here:

* ``rmrctc``: the paper's controller, Eq 54 as printed: the model without V at the model
  rate, a PID torque on (model - plant) plus tau_M and tau_f at the base rate.
* ``rmrctc-weighted``: Eq 54 with the PID's output an acceleration that the model tick's mass
  matrix turns into torque, so the loop sees about the same unit inertia at every pose.
* ``rmrctc-observer``: the controller for a plant that is not the model (the realistic
  condition set's default): the inertia-weighted PD with a disturbance observer matched to the
  sampled loop, and tau_f's scale learnt per joint from the observer (core/control/observer.py).
* ``mrctc``: the model with V at the base rate, a PID without tau_f (Section 4.2).
* ``ctc``: computed torque on the plant's own state at the base rate (Section 4.1); the model
  node then hands the reference itself to the joint controller.
"""
from dataclasses import dataclass

import numpy as np

from exo_rmrctc.core.control.computed_torque import ComputedTorque
from exo_rmrctc.core.control.joint import JointController
from exo_rmrctc.core.control.reference import PassThrough
from exo_rmrctc.core.control.reference import ReferenceModel
from exo_rmrctc.core.param_spec import f7
from exo_rmrctc.core.param_spec import Param

__all__ = ['Law', 'LAWS', 'CONTROLLER_NAMES', 'RECOMMENDED', 'PAPER', 'by_name', 'DESIGNED_OWN',
           'idle_gains', 'HOLD_GAINS']

# Each controller's own shipped gains: `exo-rmrctc gains --design` for the default rates
# (docs/gains.md); test/core/tuning/test_design.py checks that the design reproduces them.
DESIGNED_OWN = {
    'weighted': {'kp': [6855.0] * 7, 'ki': [93140.0] * 7, 'kv': [168.2] * 7},
    'observer': {'kp': [1600.0] * 7, 'kv': [80.0] * 7, 'observer_hz': 25.0},
    'ctc': {'kp': [202500.0] * 7, 'kv': [900.0] * 7},
}


@dataclass(frozen=True)
class Law:
    """One control law by name. joint: its joint law, a class of the JointLaw interface
    (core/control/law.py); gains: the joint_controller parameters of its feedback's kp, ki,
    kv (None: that gain is zero); gain_units of its feedback; model: 'reference' (the
    reference model of Eq 54), 'reference+V' (with V, MRCTC) or 'pass' (the reference
    itself, for CTC); base_rate: the model ticks every base period instead of every
    model_rate_ratio; friction_feedforward, weighted, observer: JointController's variants
    (tau_f; the inertia-weighted output; the disturbance observer);
    params: the joint_controller parameters (core/param_spec.Param) only this law reads."""

    name: str
    summary: str
    joint: type = JointController
    gains: tuple = ('kp', 'ki', 'kv')
    gain_units: str = 'N m/rad, N m/(rad s), N m s/rad'
    model: str = 'reference'
    base_rate: bool = False
    friction_feedforward: bool = True
    weighted: bool = False
    observer: bool = False
    params: tuple = ()

    @property
    def needs_mass(self):
        """Whether the joint law uses the model tick's mass matrix."""
        return self.joint.needs_mass_for(self)

    def model_ratio(self, shared):
        """Base periods per model tick (the shared parameters' model_rate_ratio, or 1)."""
        return 1 if self.base_rate else shared['model_rate_ratio']

    def reference_model(self, model, p, period, with_mass=True):
        """The object loop 1 steps: a ReferenceModel of the model_node parameters p (kp, kv,
        include_coriolis) over `period` s, handing on its mass matrix with_mass, or for CTC
        the reference passed through."""
        if self.model == 'pass':
            return PassThrough(period)
        return ReferenceModel(model, p['kp'], p['kv'], period,
                              include_coriolis=self.model == 'reference+V'
                              or p['include_coriolis'], with_mass=with_mass)

    def pid_gains(self, p):
        """(kp, ki, kv) of its PID from the joint_controller parameters p."""
        return tuple(np.asarray(p[name], dtype=float) if name else np.zeros(len(p['joints']))
                     for name in self.gains)

    def joint_controller(self, p, friction, model):
        """The joint law loop 2 steps (core/control/law.JointLaw), from the joint_controller
        parameters p; friction : the FrictionModel of tau_f; model : the controller's
        LowerLimbModel."""
        return self.joint.build(self, p, friction, model)

    def sampled_loop(self, p):
        """The joint law's loop for the stability analysis (core/tuning/sampled.py), from
        the joint_controller parameters p."""
        return self.joint.sampled_loop(self, p)


LAWS = {k.name: k for k in (
    Law('rmrctc', "the paper's controller, Eq 54 as printed: the model without V at the "
         'model rate; a PID torque plus tau_M and tau_f at the base rate'),
    Law('rmrctc-weighted', "Eq 54 with the PID's output an acceleration through the model's "
         'mass matrix', gains=('weighted_kp', 'weighted_ki', 'weighted_kv'),
         gain_units='1/s^2, 1/s^3, 1/s', weighted=True, params=(
             f7('weighted_kp', DESIGNED_OWN['weighted']['kp'], 'rmrctc-weighted: PID '
                "proportional gain, an acceleration the model's mass matrix turns into torque",
                lo=0, unit='1/s^2'),
             f7('weighted_ki', DESIGNED_OWN['weighted']['ki'], 'rmrctc-weighted: PID integral '
                'gain', lo=0, unit='1/s^3'),
             f7('weighted_kv', DESIGNED_OWN['weighted']['kv'], 'rmrctc-weighted: PID '
                'derivative gain', lo=0, unit='1/s'))),
    Law('rmrctc-observer', 'for a plant that is not the model: the inertia-weighted PD, a '
         "disturbance observer matched to the sampled loop, tau_f's scale learnt",
         gains=('observer_kp', None, 'observer_kv'), gain_units='1/s^2, -, 1/s',
         weighted=True, observer=True, params=(
             f7('observer_kp', DESIGNED_OWN['observer']['kp'], 'rmrctc-observer: PD '
                "proportional gain, an acceleration the model's mass matrix turns into torque",
                lo=0, unit='1/s^2'),
             f7('observer_kv', DESIGNED_OWN['observer']['kv'], 'rmrctc-observer: PD '
                'derivative gain', lo=0, unit='1/s'),
             Param('observer_hz', 'float', DESIGNED_OWN['observer']['observer_hz'],
                   "rmrctc-observer: the disturbance observer's bandwidth", lo=1e-3, hi=500.0,
                   read_only=True, unit='Hz'),
             Param('observer_delay_periods', 'int', 2, 'rmrctc-observer: the command delay '
                   'the observer assumes, base periods from the state a command answers to '
                   'the period it acts over', lo=0, hi=100, read_only=True),
             Param('observer_order', 'int', 1, "rmrctc-observer: the order of the observer's "
                   'Q filter (1 or 2 first-order low-passes of observer_hz in series)', lo=1,
                   hi=2, read_only=True),
             Param('friction_adaptation_s', 'float', 0.1, "rmrctc-observer: tau_f's scale per "
                   "joint is learnt from the observer's estimate with this time constant (0: "
                   'tau_f as the friction model gives it)', lo=0, hi=1e4, read_only=True,
                   unit='s'))),
    Law('mrctc', 'MRCTC (Section 4.2): the model with V at the base rate; a PID without tau_f',
         model='reference+V', base_rate=True, friction_feedforward=False),
    Law('ctc', "CTC (Section 4.1): computed torque on the plant's state at the base rate",
         joint=ComputedTorque, gains=('ctc_kp', None, 'ctc_kv'), gain_units='1/s^2, -, 1/s',
         model='pass', base_rate=True, friction_feedforward=False, params=(
             f7('ctc_kp', DESIGNED_OWN['ctc']['kp'], 'ctc: proportional gain', lo=0,
                unit='1/s^2'),
             f7('ctc_kv', DESIGNED_OWN['ctc']['kv'], 'ctc: derivative gain', lo=0,
                unit='1/s'))),
)}
CONTROLLER_NAMES = tuple(LAWS)
PAPER = 'rmrctc'
# the controller of the realistic condition set (config/realistic.yaml), chosen by the
# measurements of docs/results.md
RECOMMENDED = 'rmrctc-observer'


# the joint_controller gains the hold and gravity modes read whatever the law
# (core/control/modes.py)
HOLD_GAINS = ('kp', 'kv')


def idle_gains(controller, names):
    """{name: the laws that read it} of the gain parameters among names that the controller
    does not read: another law's gains, neither its own nor the hold mode's."""
    read = set(by_name(controller).gains) | set(HOLD_GAINS)
    idle = {}
    for name in names:
        if name in read:
            continue
        laws = [law.name for law in LAWS.values() if name in law.gains]
        if laws:
            idle[name] = laws
    return idle


def by_name(name):
    """The Law of a controller name; ValueError naming the known ones."""
    try:
        return LAWS[name]
    except KeyError:
        raise ValueError(f'controller must be one of {list(LAWS)} (controller: {name!r})') \
            from None

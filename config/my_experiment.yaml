# A template for your own experiment: copy it, keep what you change, delete the rest.
#
#   cp config/my_experiment.yaml my_experiment.yaml
#   exo-rmrctc simulate --config my_experiment.yaml --out out/mine      # offline
#   exo-rmrctc run --config my_experiment.yaml --sim-time --bag out/mine.mcap   # the graph
#   exo-rmrctc gains my_experiment.yaml --check                         # are the loops stable?
#
# A --config file is layered on the realistic set (config/realistic.yaml; on the built-in
# ideal set with --conditions ideal): it changes only the parameters it names, and a later
# --config file wins over an earlier one. Every command's first line says what it runs: check
# there that your subject, payload and controller are the ones you meant. A file that sets the
# gains of a controller other than the one running gets a warning naming both.
#
# Units: lb and in for people (as the paper's anthropometry, Eqs 1-21), kg, rad, N m, s.
# Each parameter's bounds and meaning: exo_rmrctc/core/param_tables.py; a value out of its
# bounds is refused with one line naming it.

/**:
  ros__parameters:
    # The controller and its model of the wearer. The model is what the controller computes
    # with; `paper` is Table 5's subject (163 lb, 67 in), `weight_height` the person below.
    controller: rmrctc-observer          # `exo-rmrctc controllers` lists the others
    model_subject: weight_height
    model_weight_lb: 150.0
    model_height_in: 65.0
    model_payload_kg: 1.0                # what is strapped to the foot, weighed and entered

plant_simulator:
  ros__parameters:
    # The simulated person: who is really in the leg. Here 5 lb heavier and an inch taller
    # than the model, as an estimate of the wearer's segments would be off.
    plant_subject: weight_height         # or paper, or model (the model's own subject)
    plant_weight_lb: 155.0
    plant_height_in: 66.0
    payload_kg: 1.0                      # the real mass at the foot
    # Joint friction against what the controller's tau_f assumes (1: as modelled).
    friction_scale: 1.25
    omega_brk_scale: 1.25
    # Sensors and timing: 18-bit absolute encoders, a command acting one 1 ms period after
    # the state it answers (in real time the host's own delay adds to it).
    encoder_bits: 18
    delay_periods: 1

joint_controller:
  ros__parameters:
    # rmrctc-observer's gains, per joint (hip abduction, hip flexion, hip rotation, knee
    # flexion, knee rotation, ankle dorsiflexion, ankle pronation): a PD on the model's
    # acceleration, 1/s^2 and 1/s, and the disturbance observer's bandwidth. These are the
    # realistic set's; `exo-rmrctc gains --design my_experiment.yaml` designs them for your
    # conditions, and `exo-rmrctc gains my_experiment.yaml --check` checks them over the
    # whole range of motion before you run them on anyone (docs/gains.md).
    observer_kp: [900.0, 900.0, 1600.0, 900.0, 1600.0, 1600.0, 1600.0]
    observer_kv: [60.0, 60.0, 80.0, 60.0, 80.0, 80.0, 80.0]
    observer_hz: 25.0

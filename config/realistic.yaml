# The realistic condition set: what the controller meets on an exoskeleton, where its model
# is not the person in it. `exo-rmrctc simulate`, `compare` and `robustness` start from this
# file unless --config or --conditions ideal is given (docs/results.md).
#
# - The controller's model is the nominal subject (Table 5: 163 lb, 67 in); the plant is
#   another person, heavier and taller (180 lb, 70 in), with 1 kg at the foot (a shoe and a
#   foot plate), which is weighed and entered (model_payload_kg): what is strapped to the foot
#   is known, the person's segments are not.
# - Friction is known only nominally: tau_f uses Table 5's rule with w_brk = 0.1 rad/s; the
#   plant's friction torques are 1.25 times that, its w_brk 1.25 times the model's.
# - Every command takes effect one base period after the state it answers.
# - Positions come from 18-bit absolute encoders; velocities are estimated from them
#   (backward difference, first-order low-pass at velocity_filter_hz, a cutoff per joint).
# - The design is for the torque the wearer feels as well as for the error: the encoder's
#   quantization, differentiated, reaches the torque through the feedback and the observer,
#   multiplied by each joint's inertia. The heavy joints (hip abduction and flexion, knee
#   flexion) take a slow velocity filter and a softer PD, the light ones (knee rotation, the
#   ankle) a fast filter and the stiff PD their tracking needs and their small inertia affords
#   (docs/results.md, "A smoother controller", has the trade-off; `exo-rmrctc gains` the
#   noise figure).
# - The controller is rmrctc-observer, the one that meets the paper's figures here and over
#   the grid of other subjects, payloads, delays and friction of docs/results.md; every other
#   controller runs by name (--controller, or the controller parameter) with its own gains
#   below.
# - Gains: `exo-rmrctc gains --design config/realistic.yaml` (docs/gains.md).
/**:
  ros__parameters:
    controller: rmrctc-observer
    model_subject: paper
    model_payload_kg: 1.0
    friction_omega_brk: 0.1
    velocity_filter_hz: [30.0, 30.0, 200.0, 30.0, 200.0, 200.0, 200.0]
plant_simulator:
  ros__parameters:
    plant_subject: weight_height
    plant_weight_lb: 180.0
    plant_height_in: 70.0
    payload_kg: 1.0
    friction_scale: 1.25
    omega_brk_scale: 1.25
    encoder_bits: 18
    delay_periods: 1
joint_controller:
  ros__parameters:
    kp: [135.7, 281.4, 3.441, 76.32, 19.41, 17.77, 6.416]
    ki: [133.4, 288.4, 1.673, 75.52, 104.8, 79.84, 28.07]
    kv: [24.46, 39.4, 2.359, 11.07, 1.197, 1.068, 0.3959]
    ctc_kp: [8664.0, 8664.0, 21510.0, 8664.0, 21510.0, 21510.0, 21510.0]
    ctc_kv: [186.2, 186.2, 293.3, 186.2, 293.3, 293.3, 293.3]
    weighted_kp: [3356.0, 3356.0, 6855.0, 3356.0, 6855.0, 6855.0, 6855.0]
    weighted_ki: [31910.0, 31910.0, 93140.0, 31910.0, 93140.0, 93140.0, 75440.0]
    weighted_kv: [117.7, 117.7, 168.2, 117.7, 168.2, 168.2, 168.2]
    observer_kp: [900.0, 900.0, 1600.0, 900.0, 1600.0, 1600.0, 1600.0]
    observer_kv: [60.0, 60.0, 80.0, 60.0, 80.0, 80.0, 80.0]
model_node:
  ros__parameters:
    kp: [2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0]
    kv: [90.0, 90.0, 90.0, 90.0, 90.0, 90.0, 90.0]

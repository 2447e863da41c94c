# exo_rmrctc default parameters (ROS 2 parameter YAML). Read by every node (`--params-file`)
# and by the offline tools (`exo-rmrctc simulate --config`). "/**" holds what all nodes share.
# Gains: designed for the sampled loops (docs/gains.md, `exo-rmrctc gains --design`).
# Section "ctc" is read by the offline simulator only.
/**:
  ros__parameters:
    base_period_s: 0.001
    model_rate_ratio: 10
    lockstep: false
    duration_s: 0.0
    realtime_priority: 80
    joints: [hip_abduction, hip_flexion, hip_rotation, knee_flexion, knee_rotation, ankle_dorsiflexion,
      ankle_pronation]
    scenario: sequential
    csv_path: ''
    amplitude_deg: [30.0, 60.0, 30.0, 60.0, 20.0, 20.0, 20.0]
    period_s: 4.0
    cycles: 2
    model_subject: paper
    model_weight_lb: 163.0
    model_height_in: 67.0
    friction_omega_brk: 0.1
    friction_viscous: 0.1
    friction_coulomb_ratio: 0.1
    friction_breakaway_ratio: 0.15
    friction_peak_torque_nm: []
trajectory_publisher:
  ros__parameters: {rate_ratio: 10}
model_node:
  ros__parameters:
    kp: [2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0]
    kv: [90.0, 90.0, 90.0, 90.0, 90.0, 90.0, 90.0]
    include_coriolis: false
joint_controller:
  ros__parameters:
    kp: [2324.0, 5876.0, 43.74, 983.6, 216.0, 779.0, 97.05]
    ki: [14180.0, 35590.0, 109.2, 4869.0, 4032.0, 28680.0, 2039.0]
    kv: [102.8, 171.9, 5.841, 35.2, 3.859, 7.052, 1.54]
    effort_limit: [150.0, 150.0, 60.0, 150.0, 40.0, 80.0, 40.0]
    friction_feedforward: true
plant_simulator:
  ros__parameters:
    plant_subject: model
    plant_weight_lb: 163.0
    plant_height_in: 67.0
    payload_kg: 0.0
    friction_scale: 1.0
    effort_limit: [150.0, 150.0, 60.0, 150.0, 40.0, 80.0, 40.0]
    substeps_min: 1
    clock_ratio: 10
    friction_ratio: 10
    start_paused: true
ctc:
  ros__parameters:
    kp: [202500.0, 202500.0, 202500.0, 202500.0, 202500.0, 202500.0, 202500.0]
    kv: [900.0, 900.0, 900.0, 900.0, 900.0, 900.0, 900.0]

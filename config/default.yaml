# exo_rmrctc default parameters (ROS 2 parameter YAML). Read by every node (`--params-file`)
# and by the offline tools (`exo-rmrctc simulate --config`). "/**" holds what all nodes share.
# Gains: designed for the sampled loops (docs/gains.md, `exo-rmrctc gains --design`).
# Section "ctc" is read by the offline simulator only.
/**:
  ros__parameters:
    base_period_s: 0.001
    model_rate_ratio: 10
    lockstep: false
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
    kp: [3742.0, 38220.0, 108.9, 6542.0, 438.3, 223.6, 80.1]
    ki: [35760.0, 1111000.0, 429.4, 157100.0, 10920.0, 4411.0, 1529.0]
    kv: [130.5, 438.3, 9.213, 90.78, 5.866, 3.778, 1.399]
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
    duration_s: 0.0
    clock_ratio: 10
    friction_ratio: 10
    start_paused: true
ctc:
  ros__parameters:
    kp: [43840.0, 43840.0, 43840.0, 43840.0, 43840.0, 43840.0, 43840.0]
    kv: [418.8, 418.8, 418.8, 418.8, 418.8, 418.8, 418.8]

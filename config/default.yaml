# exo_rmrctc default parameters (ROS 2 parameter YAML): the built-in defaults, the ideal
# condition set. Read by every node (`--params-file`) and by the offline tools (`exo-rmrctc
# simulate --config`). "/**" holds what all nodes share. Gains: designed for the sampled loops
# (docs/gains.md, `exo-rmrctc gains --design`).
/**:
  ros__parameters:
    base_period_s: 0.001
    model_rate_ratio: 10
    lockstep: false
    clock_ratio: 10
    duration_s: 0.0
    realtime_priority: 80
    joints: [hip_abduction, hip_flexion, hip_rotation, knee_flexion, knee_rotation, ankle_dorsiflexion,
      ankle_pronation]
    controller: rmrctc
    scenario: sequential
    csv_path: ''
    amplitude_deg: [30.0, 60.0, 30.0, 60.0, 20.0, 20.0, 20.0]
    period_s: 4.0
    cycles: 2
    model_subject: paper
    model_weight_lb: 163.0
    model_height_in: 67.0
    model_payload_kg: 0.0
    friction_omega_brk: 0.1
    friction_viscous: 0.1
    friction_coulomb_ratio: 0.1
    friction_breakaway_ratio: 0.15
    friction_peak_torque_nm: []
    velocity_filter_hz: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
trajectory_publisher:
  ros__parameters: {}
model_node:
  ros__parameters:
    kp: [2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0]
    kv: [90.0, 90.0, 90.0, 90.0, 90.0, 90.0, 90.0]
    include_coriolis: false
    reference_timeout_s: 0.1
    rejoin_s: 1.0
joint_controller:
  ros__parameters:
    kp: [2324.0, 5876.0, 43.74, 983.6, 216.0, 779.0, 97.05]
    ki: [14180.0, 35590.0, 109.2, 4869.0, 4032.0, 28680.0, 2039.0]
    kv: [102.8, 171.9, 5.841, 35.2, 3.859, 7.052, 1.54]
    effort_limit: [150.0, 150.0, 60.0, 150.0, 40.0, 80.0, 40.0]
    friction_feedforward: true
    weighted_kp: [6855.0, 6855.0, 6855.0, 6855.0, 6855.0, 6855.0, 6855.0]
    weighted_ki: [93140.0, 93140.0, 93140.0, 93140.0, 93140.0, 93140.0, 93140.0]
    weighted_kv: [168.2, 168.2, 168.2, 168.2, 168.2, 168.2, 168.2]
    ctc_kp: [202500.0, 202500.0, 202500.0, 202500.0, 202500.0, 202500.0, 202500.0]
    ctc_kv: [900.0, 900.0, 900.0, 900.0, 900.0, 900.0, 900.0]
    observer_kp: [1600.0, 1600.0, 1600.0, 1600.0, 1600.0, 1600.0, 1600.0]
    observer_kv: [80.0, 80.0, 80.0, 80.0, 80.0, 80.0, 80.0]
    observer_hz: 25.0
    observer_delay_periods: 2
    observer_order: 1
    friction_adaptation_s: 0.1
    max_state_age_s: 0.02
    state_timeout_s: 0.05
    model_timeout_s: 0.05
    safe_damping: [10.0, 10.0, 2.0, 5.0, 0.3, 0.5, 0.2]
    resume_ramp_s: 0.2
    model_restart_after_s: 0.5
    max_following_error_deg: 10.0
plant_simulator:
  ros__parameters:
    engine: builtin
    plant_subject: model
    plant_weight_lb: 163.0
    plant_height_in: 67.0
    payload_kg: 0.0
    friction_scale: 1.0
    omega_brk_scale: 1.0
    encoder_bits: 0
    effort_limit: [150.0, 150.0, 60.0, 150.0, 40.0, 80.0, 40.0]
    delay_periods: 0
    substeps_min: 1
    friction_ratio: 10
    start_paused: true
    command_timeout_s: 0.05
    safe_damping: [10.0, 10.0, 2.0, 5.0, 0.3, 0.5, 0.2]
    resume_ramp_s: 0.2
    end_stops: true
    range_guard: true
    heartbeat_timeout_s: 0.0
    continuous_torque: [50.0, 50.0, 20.0, 50.0, 13.3, 26.7, 13.3]
    thermal_time_constant_s: 60.0
    thermal_warn_at: 0.8
simulator:
  ros__parameters: {delay_from: ''}

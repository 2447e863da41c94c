# Table 5's gains exactly as printed (loop 1 PD, loop 2 PID), everything else as default.
# `exo-rmrctc gains --conditions ideal config/paper_table5.yaml` shows why they cannot run as
# sampled loops at 100 Hz / 1 kHz: every loop is unstable (docs/gains.md). Kept to reproduce
# the analysis (on the ideal set, the paper's own conditions).
model_node:
  ros__parameters:
    kp: [500.0, 500.0, 500.0, 500.0, 500.0, 500.0, 500.0]
    kv: [7500.0, 7500.0, 7500.0, 7500.0, 7500.0, 7500.0, 7500.0]
joint_controller:
  ros__parameters:
    kp: [10000.0, 10000.0, 10000.0, 10000.0, 10000.0, 10000.0, 10000.0]
    ki: [250.0, 250.0, 250.0, 250.0, 250.0, 250.0, 250.0]
    kv: [55000.0, 50000.0, 5500.0, 300.0, 5500.0, 5500.0, 5500.0]

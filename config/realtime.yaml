# Gains for real-time runs of the graph on a shared 2-core host: the design of
# config/default.yaml for commands up to 8 base periods late (`exo-rmrctc gains --design
# --delay 8`); check with `exo-rmrctc gains config/realtime.yaml --delay 8`. `exo-rmrctc run`
# uses this file in real-time mode unless --config is given. docs/gains.md says why.
model_node:
  ros__parameters:
    kp: [2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0]
    kv: [90.0, 90.0, 90.0, 90.0, 90.0, 90.0, 90.0]
joint_controller:
  ros__parameters:
    kp: [126.4, 1269.0, 3.697, 218.2, 14.61, 7.484, 2.682]
    ki: [221.9, 6723.0, 2.685, 957.1, 66.42, 27.01, 9.37]
    kv: [23.99, 79.87, 1.697, 16.58, 1.071, 0.6913, 0.256]
ctc:
  ros__parameters:
    kp: [1443.0, 1443.0, 1443.0, 1443.0, 1443.0, 1443.0, 1443.0]
    kv: [75.98, 75.98, 75.98, 75.98, 75.98, 75.98, 75.98]

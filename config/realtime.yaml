# Gains for real-time runs of the graph on a shared 2-core host: the design of
# config/default.yaml for commands up to 4 base periods late (`exo-rmrctc gains --design
# --delay 4`); check with `exo-rmrctc gains config/realtime.yaml --delay 4`. `exo-rmrctc run`
# uses this file in real-time mode unless --config is given. docs/gains.md says why.
model_node:
  ros__parameters:
    kp: [2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0]
    kv: [90.0, 90.0, 90.0, 90.0, 90.0, 90.0, 90.0]
joint_controller:
  ros__parameters:
    kp: [447.9, 4504.0, 13.1, 774.0, 51.82, 26.55, 9.514]
    ki: [1481.0, 44940.0, 17.9, 6395.0, 443.8, 180.4, 62.59]
    kv: [45.16, 150.5, 3.194, 31.23, 2.017, 1.302, 0.4821]
ctc:
  ros__parameters:
    kp: [5126.0, 5126.0, 5126.0, 5126.0, 5126.0, 5126.0, 5126.0]
    kv: [143.2, 143.2, 143.2, 143.2, 143.2, 143.2, 143.2]

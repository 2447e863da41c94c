# Gains for real-time runs of the graph on a shared 2-core host: the design of
# config/default.yaml for commands up to 4 base periods late (`exo-rmrctc gains --design
# --delay 4`), whose coupled loop on the tuned subject also stays stable at nominal gains up to 8
# periods; check with
# `exo-rmrctc gains config/realtime.yaml --conditions ideal --delay 4`. A real-time
# `exo-rmrctc run --conditions ideal` layers this file (the realistic set, run's default,
# carries its own gains). docs/gains.md says why.
model_node:
  ros__parameters:
    kp: [2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0, 2025.0]
    kv: [90.0, 90.0, 90.0, 90.0, 90.0, 90.0, 90.0]
joint_controller:
  ros__parameters:
    kp: [67.26, 190.9, 1.297, 32.81, 6.3, 21.5, 3.317]
    ki: [69.81, 208.5, 0.5577, 29.66, 18.81, 131.5, 12.89]
    kv: [17.5, 30.98, 1.006, 6.429, 0.7032, 1.172, 0.2847]
    ctc_kp: [5126.0, 5126.0, 5126.0, 5126.0, 5126.0, 5126.0, 5126.0]
    ctc_kv: [143.2, 143.2, 143.2, 143.2, 143.2, 143.2, 143.2]

# The inertia-weighted PID on top of the realistic set: the PID's output is an acceleration
# that the model tick's mass matrix turns into torque, so the loop sees M_model^-1 M (about
# identity) at every pose instead of M. Gains: `exo-rmrctc gains --design` of
# config/realistic.yaml with this section (docs/gains.md). Offline simulator only: the graph's
# /exo/model_state does not carry M. Use with `--config` after merging, or through
# `exo-rmrctc results`, which runs it beside Eq 54's PID (docs/results.md).
joint_controller:
  ros__parameters:
    pid_inertia: model
    kp: [6855.0, 6855.0, 6855.0, 6855.0, 6855.0, 6855.0, 6855.0]
    ki: [93140.0, 93140.0, 93140.0, 93140.0, 93140.0, 93140.0, 93140.0]
    kv: [168.2, 168.2, 168.2, 168.2, 168.2, 168.2, 168.2]

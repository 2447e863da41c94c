# A disturbance observer on Eq 54's PID, on top of the realistic set: it estimates the torque
# the plant takes beyond what the model explains (payload, another person's inertia, friction
# unlike tau_f) from the plant's velocity against the model's, through the model tick's mass
# matrix, and subtracts it from the command. At 80 Hz every joint meets the paper's Section 5
# under the realistic set, but only with one period of delay and subjects near the model's
# size: docs/results.md measures where it diverges. Offline simulator only: the graph's
# /exo/model_state does not carry M. Use as `exo-rmrctc simulate --config config/observer.yaml`.
joint_controller:
  ros__parameters:
    observer_hz: 80.0

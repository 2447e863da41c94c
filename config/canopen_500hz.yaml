# The graph at the CANopen bus's rate: 500 Hz, which two 1 Mbit/s classic CAN buses carry for
# the seven drives of config/canopen.yaml under its 70 % load limit (docs/canopen.md, "The bus
# load"). Layer it on the condition set: `exo-rmrctc params --config config/canopen_500hz.yaml`.
# The model keeps its 100 Hz (model_rate_ratio 5); the observer's bandwidth is
# `exo-rmrctc gains --design config/realistic.yaml config/canopen_500hz.yaml`'s for the 2 ms
# period (the 1 kHz gains' observer is unstable at 2 ms with delays, `exo-rmrctc gains --check`).
/**:
  ros__parameters:
    base_period_s: 0.002
    model_rate_ratio: 5
joint_controller:
  ros__parameters:
    observer_hz: 5.0

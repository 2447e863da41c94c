# A controller_manager for the leg (ros2_control, Jazzy), with the topic names of this
# package's graph (docs/hardware.md says what each needs from the hardware):
# - joint_state_broadcaster publishes /joint_states: every URDF joint by name (in name order),
#   stamped with the manager's update time, not the measurement's;
# - effort_controller, a JointGroupEffortController, takes /effort_controller/commands (the
#   joint controller's output) for the leg's 7 joints and writes the last one it received at
#   every cycle, for ever;
# - liveness_controller forwards the joint controller's count of its commands
#   (/liveness_controller/commands) into the driver's GPIO command interface
#   controller_liveness/count: the driver's safe torque when that count stands still for
#   command_timeout_s, which is what ends a dead controller's held torque;
# - driver_liveness_broadcaster publishes the driver's count of its measurements (the GPIO
#   state interface exo_driver/measurements, as a position) on
#   /driver_liveness_broadcaster/joint_states, which the joint controller watches with
#   driver_liveness: a frozen driver's state would otherwise come back fresh by its stamp.
# With topic-based hardware (the simulated leg), whose interfaces are its joints' only, load
# joint_state_broadcaster and effort_controller alone: plant_simulator with
# behind_controller_manager watches the liveness topic and publishes its count itself.
controller_manager:
  ros__parameters:
    update_rate: 1000  # Hz: the base rate
    # On purpose: the driver's ActuatorGuard clips the effort and fades outward torque near
    # the end stops (core/safety/actuator_guard.py); the manager's limiter would zero the
    # outward effort at the URDF's position limit, where the knee starts (its upper limit, 0,
    # is the standing pose), and Jazzy leaves it off by default.
    enforce_command_limits: false
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    effort_controller:
      type: effort_controllers/JointGroupEffortController
    liveness_controller:
      type: forward_command_controller/ForwardCommandController
    driver_liveness_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster

joint_state_broadcaster:
  ros__parameters:
    update_rate: 1000  # Hz
    frame_id: base_link

effort_controller:
  ros__parameters:
    joints:
      - hip_abduction
      - hip_flexion
      - hip_rotation
      - knee_flexion
      - knee_rotation
      - ankle_dorsiflexion
      - ankle_pronation

liveness_controller:
  ros__parameters:
    joints:
      - controller_liveness
    interface_name: count

driver_liveness_broadcaster:
  ros__parameters:
    update_rate: 100  # Hz: the model rate
    use_local_topics: true
    joints:
      - exo_driver
    interfaces:
      - measurements
    map_interface_to_joint_state:
      position: measurements

# A controller_manager for the leg (ros2_control), with the topic names of this package's
# graph: joint_state_broadcaster publishes /joint_states, and effort_controller, a
# JointGroupEffortController, takes /effort_controller/commands (std_msgs/Float64MultiArray,
# the joint controller's output) for the leg's 7 joints. The hardware is the URDF's
# <ros2_control> block (`exo-rmrctc urdf`; docs/hardware.md says how to swap in a driver).
# A JointGroupEffortController holds its last command for ever when its publisher stops:
# keep the command timeout of core/actuator_guard.py in the driver (docs/hardware.md).
controller_manager:
  ros__parameters:
    update_rate: 1000  # Hz: the base rate
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    effort_controller:
      type: effort_controllers/JointGroupEffortController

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

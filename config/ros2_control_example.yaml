# The <ros2_control> block of a driver for the real leg, for
#   exo-rmrctc urdf --ros2-control config/ros2_control_example.yaml -o leg.urdf
# (docs/hardware.md, "Step by step"). A plain mapping, not ROS 2 parameter YAML: no node reads
# it, the urdf command writes it into the URDF. Each key has an option of the same meaning,
# which wins over the file (exo-rmrctc urdf --help). Joints by the leg's names, without the
# prefix; the plugin, its parameters and the gear ratios here are an example's, not a leg's.
hardware_plugin: my_exo_driver/ExoSystem
hardware_params:          # the <hardware>'s <param>s: NAME: VALUE
  can_interface: can0
  cycle_rate_hz: 1000
joint_params:             # each joint's own <param>s: JOINT: {NAME: VALUE}
  hip_abduction: {node_id: 1}
  hip_flexion: {node_id: 2}
  hip_rotation: {node_id: 3}
  knee_flexion: {node_id: 4}
  knee_rotation: {node_id: 5}
  ankle_dorsiflexion: {node_id: 6}
  ankle_pronation: {node_id: 7}
gear_ratios:              # a SimpleTransmission each: motor turns per joint turn, > 0
  hip_abduction: 100
  hip_flexion: 100
  hip_rotation: 50
  knee_flexion: 100
  knee_rotation: 50
  ankle_dorsiflexion: 80
  ankle_pronation: 50
initial_state:            # state interfaces' initial_value (none: NaN): JOINT: {INTERFACE: VALUE}
  knee_flexion: {position: 0.0, velocity: 0.0}
# The effort commands keep no initial_value, so they start at NaN, which the driver answers
# with the safe torque until a controller has written (docs/hardware.md, Liveness, 4.).
initial_command: {}
# Before every link and joint name; with one, the graph's joints and
# config/ros2_controllers.yaml must name the prefixed joints.
prefix: ''
# controller_liveness/count and exo_driver/measurements (docs/hardware.md, Liveness)
liveness_gpio: true

# The CANopen driver (`canopen_driver`, docs/canopen.md): seven CiA 402 torque drives, one per
# joint, and the bus they share. The drive emulator (`drive_emulator`) reads the same file, so
# that it answers as the drives configured here would. On the exoskeleton, change the bus's
# interface and channel (socketcan, can0) and each joint's node id, EDS, gear ratio, encoder,
# motor data, direction and zero to the real drives' (docs/canopen.md, "Commissioning").
#
# The cycle's rate is the graph's base rate (base_period_s): at 1 Mbit/s one classic bus
# carries these seven drives at 250 Hz under max_bus_load, two buses at 500 Hz
# (config/canopen_500hz.yaml layers the graph's rate and gains for it); the driver refuses a
# rate that would load a bus over max_bus_load, naming the rate that fits.
canopen_driver:
  ros__parameters:
    buses: [leg_a, leg_b]
    max_bus_load: 0.7
    # a real bus would take 50 / 150 ms; the emulated one shares a loaded 2-core host with
    # the graph, whose Python processes stall for up to 200 ms (docs/canopen.md, "What was
    # tested here")
    heartbeat_ms: 100
    heartbeat_consumer_ms: 500
    master_node_id: 100
    master_heartbeat_ms: 100
    drive_consumer_ms: 1000
    sdo_timeout_s: 0.5
    boot_timeout_s: 10.0
    # 4 bytes out, 8 + 4 in: position, velocity, torque and statusword (12 bytes) do not fit
    # one classic frame
    rpdo1: [controlword, target_torque]
    tpdo1: [statusword, torque_actual, position_actual]
    tpdo2: [velocity_actual]
    # the hip's three drives on one bus, the knee's and the ankle's four on the other
    # (udp_multicast on an interface-local group: this host only; a port of its own each,
    # since Linux hands a socket every group's datagrams to its port, docs/canopen.md)
    leg_a:
      interface: udp_multicast
      channel: 'ff11::4578:6f61'
      port: 43113
      bitrate: 1000000
    leg_b:
      interface: udp_multicast
      channel: 'ff11::4578:6f62'
      port: 43114
      bitrate: 1000000
    hip_abduction:
      bus: leg_a
      node_id: 1
      eds: exo_drive.eds
      gear_ratio: 100.0
      increments_per_rev: 4096
      rated_torque_mnm: 500
      torque_constant: 0.07
      direction: 1
      zero_offset: 0
    hip_flexion:
      bus: leg_a
      node_id: 2
      eds: exo_drive.eds
      gear_ratio: 100.0
      increments_per_rev: 4096
      rated_torque_mnm: 500
      torque_constant: 0.07
      direction: -1
      zero_offset: 125000
    hip_rotation:
      bus: leg_a
      node_id: 3
      eds: exo_drive.eds
      gear_ratio: 80.0
      increments_per_rev: 4096
      rated_torque_mnm: 250
      torque_constant: 0.05
      direction: 1
      zero_offset: -4000
    knee_flexion:
      bus: leg_b
      node_id: 4
      eds: exo_drive.eds
      gear_ratio: 100.0
      increments_per_rev: 4096
      rated_torque_mnm: 500
      torque_constant: 0.07
      direction: -1
      zero_offset: 0
    knee_rotation:
      bus: leg_b
      node_id: 5
      eds: exo_drive.eds
      gear_ratio: 80.0
      increments_per_rev: 4096
      rated_torque_mnm: 200
      torque_constant: 0.04
      direction: 1
      zero_offset: 0
    ankle_dorsiflexion:
      bus: leg_b
      node_id: 6
      eds: exo_drive.eds
      gear_ratio: 100.0
      increments_per_rev: 4096
      rated_torque_mnm: 300
      torque_constant: 0.05
      direction: 1
      zero_offset: 2048
    ankle_pronation:
      bus: leg_b
      node_id: 7
      eds: exo_drive.eds
      gear_ratio: 80.0
      increments_per_rev: 4096
      rated_torque_mnm: 200
      torque_constant: 0.04
      direction: -1
      zero_offset: 0

# Where each quantity lives, per source: the same analysis and controllers read a simulated or a
# real recording through one of these mappings (docs/ros_interface.md, "Swapping to the hardware").
# Roles: rpm_command (Float64MultiArray [left, right] rpm), encoders (Int64MultiArray cumulative
# ticks), joint_states (sensor_msgs/JointState), mocap_pose (PoseStamped of the rigid body),
# markers (PointStamped per marker, or a mocap4r2 RigidBodies topic), ground_truth (sim only).
sim_node:
  rpm_command: /screw_vehicle/cmd_rpm
  encoders: /screw_vehicle/encoders
  joint_states: /joint_states
  mocap_pose: /vrpn_mocap/screw_craft/pose
  markers: [/screw_craft/marker0/pose, /screw_craft/marker1/pose, /screw_craft/marker2/pose]
  ground_truth: /sim/ground_truth/odom
  screw_power: /sim/screw_power
  screw_joints: /sim/screw_joints
hardware_vrpn_mocap:          # Arduino serial bridge + vrpn_mocap (no raw markers over VRPN)
  rpm_command: /screw_vehicle/cmd_rpm
  encoders: /screw_vehicle/encoders
  joint_states: /joint_states
  mocap_pose: /vrpn_mocap/screw_craft/pose
  markers: []
hardware_natnet_ros2:         # Arduino serial bridge + natnet_ros2 (asset "screw_craft")
  rpm_command: /screw_vehicle/cmd_rpm
  encoders: /screw_vehicle/encoders
  joint_states: /joint_states
  mocap_pose: /screw_craft/pose
  markers: [/screw_craft/marker0/pose, /screw_craft/marker1/pose, /screw_craft/marker2/pose]
hardware_mocap4r2:            # Arduino serial bridge + mocap4r2_optitrack_driver (frame "map")
  rpm_command: /screw_vehicle/cmd_rpm
  encoders: /screw_vehicle/encoders
  joint_states: /joint_states
  rigid_bodies: /rigid_bodies  # mocap4r2_msgs/RigidBodies: pose and markers per body
  rigid_body_name: "1"         # the Motive streaming ID of the craft's asset

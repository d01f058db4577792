# Parameters of lwr4_fri_bridge (ROS 2 parameters file). SI units: metres and radians;
# orientations are KUKA A, B, C (R = Rz(a) Ry(b) Rx(c)). Write every number with a decimal
# point: ROS 2 refuses arrays that mix integers and floats.
/**:
  ros__parameters:
    # Kinematics: TF frame of the robot base and its pose in the world frame [x, y, z, a, b, c].
    base_frame: lwr_base_link
    world_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Tool in use, one of tool_names; "flange" is the bare flange and has no entry in tools.
    active_tool: flange
    tool_names: [flange, tool1, tool2]
    # Pose of each tool centre point in the flange frame [x, y, z, a, b, c].
    # Placeholder geometry: replace with the measured TCPs of the cell's tools.
    tools:
      tool1: [0.0, 0.0, 0.1, 0.0, 0.0, 0.0]
      tool2: [0.0, 0.05, 0.12, 0.0, 0.0, 0.7853981633974483]

# Parameters of lwr4_fri_bridge (ROS 2 parameters file): every parameter, at its default.
# Copy it, change what your cell needs, and start the node with
#   ros2 run lwr4_fri_bridge lwr4_bridge --ros-args --params-file my_bridge.yaml
# msg_docs/ros_interface.md says what each one means and which may change at run time.
# SI units: metres, radians, seconds; orientations are KUKA A, B, C
# (R = Rz(a) Ry(b) Rx(c)). Write every number of a double array with a decimal point:
# ROS 2 refuses arrays that mix integers and floats.
/**:
  ros__parameters:
    # Network: the FRI socket (the KRC's FRI configuration sends to this port).
    fri_port: 49938
    bind_address: 0.0.0.0
    krc_address: ''          # accept measurements only from this IP; empty: from any
    # Joint names, FRI order A1 A2 E1 A3 A4 A5 A6 (as in the URDF).
    joint_names: [lwr_a1_joint, lwr_a2_joint, lwr_e1_joint, lwr_a3_joint, lwr_a4_joint,
                  lwr_a5_joint, lwr_a6_joint]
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
    # Publish the per-cycle topics every N-th FRI cycle (1: every cycle).
    joint_states_decimation: 1
    # The per-cycle topics leave in bursts this often, s (every cycle, each with its stamp).
    publish_period_s: 0.005
    # Limits (run time). speed_override 0.01..1.0 scales every motion.
    speed_override: 1.0
    # rad/s: the datasheet speeds (112.5 deg/s, A4 180 deg/s), the highest allowed.
    max_joint_velocity: [1.9634954084936207, 1.9634954084936207, 1.9634954084936207,
                         1.9634954084936207, 3.141592653589793, 1.9634954084936207,
                         1.9634954084936207]
    # rad/s^2: 2.5 x velocity.
    max_joint_acceleration: [4.908738521234052, 4.908738521234052, 4.908738521234052,
                             4.908738521234052, 7.853981633974483, 4.908738521234052,
                             4.908738521234052]
    # rad/s^3: 25 x acceleration (acceleration ramps of 0.04 s).
    max_joint_jerk: [122.7184630308513, 122.7184630308513, 122.7184630308513,
                     122.7184630308513, 196.34954084936206, 122.7184630308513,
                     122.7184630308513]
    max_cartesian_speed: 0.5        # m/s, LIN and Cartesian jog
    # Timeouts, s.
    jog_timeout_s: 0.1              # jog dead-man time
    link_timeout_s: 0.1             # no measurement for this long: link lost, the goal fails
    command_mode_timeout_s: 5.0     # a goal waits this long for command mode
    # The 1 kHz loop process and its scheduling (see msg_docs/ros_interface.md).
    loop_in_process: true
    loop_scheduling: auto           # isolated from 2 CPUs on (own CPU, SCHED_FIFO), else shared
    loop_cpu: -1                    # -1: by loop_scheduling (isolated: the last usable CPU)
    loop_realtime_priority: -1      # SCHED_FIFO priority; 0: loop_nice; -1: by loop_scheduling
    loop_nice: -20
    loop_cpu_wake_latency_us: 0     # 0: idle CPUs poll; -1: leave the idle states alone
    # The state ring in /dev/shm the loop writes every cycle into (the node names it in its
    # read-only parameter state_ring): 4096 cycles = 4.1 s at 1 kHz before a reader loses any.
    state_ring_slots: 4096
    # Where ~/record creates its bags (run time; relative: to the node's working directory).
    record_directory: lwr4_bags
    # Compliance (run time, msg_docs/compliance.md): position, joint_impedance,
    # cartesian_impedance or hand_guiding; gains ramped, FRI order / x y z rx ry rz.
    control_mode: position
    joint_stiffness: [1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0]   # Nm/rad
    joint_damping: [0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.7]
    cartesian_stiffness: [2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0]   # N/m, Nm/rad
    cartesian_damping: [0.7, 0.7, 0.7, 0.7, 0.7, 0.7]

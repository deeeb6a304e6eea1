# sim_node's ROS parameters, their defaults (installed to share/fourpin_sim/config/; the
# node reads them from there). Override with `-p name:=value` or `--params-file`;
# `ros2 param describe /sim_node NAME` tells ranges and units. The physics itself is
# config/sim.yaml of the core library.
/**:
  ros__parameters:
    # simulated s per wall s; 0: as fast as the CPU allows. Stamps and /clock are the cell
    # clock (wall time at start + simulated time): they lag wall time when the physics
    # cannot keep this pace
    real_time_factor: 1.0
    fast_chunk: 0.02          # s of simulated time per tick at real_time_factor 0
    step_rate: 100.0          # Hz (wall), physics timer
    # Hz (wall), camera/image_raw; 0: no images. A 256 px image drawn 2 x 2 supersampled
    # (config/camera.yaml) takes about 60 ms, drawn by a camera process on another core
    # and only when the scene moved
    camera_rate: 10.0
    # Hz (wall), /clock, joint_states, tf and the action's feedback, sampled by the
    # physics (every 1 / rate s of simulated time at real_time_factor 1); every message
    # wakes each subscribing rclpy node, so more costs their CPU (speed scaling: 10 Hz)
    joint_state_rate: 50.0
    # fraction 0.1..1 of their own speed at which trajectories play, settable while
    # running (the UR's speed slider); published on
    # speed_scaling_state_broadcaster/speed_scaling
    speed_scaling: 1.0
    # FollowJointTrajectory defaults for a goal that gives none: rad per joint at the end,
    # and s of cell time the arm may take beyond the trajectory's end to get there
    goal_tolerance: 0.01
    goal_time_tolerance: 1.0
    # the in-hand camera's intrinsics (read-only); defaults: config/camera.yaml's width,
    # height and fov_deg (45 deg, both axes); camera_info follows
    camera_width: 256         # px
    camera_height: 256        # px
    camera_fov: 0.7853981633974483   # rad
    seed: 0                   # seed of the initial object pose
    initial_object: "H"       # shape spawned at start-up; "" for none

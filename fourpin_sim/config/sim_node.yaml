# sim_node's ROS parameters, their defaults (installed to share/fourpin_sim/config/; the
# node reads them from there). Override with `-p name:=value` or `--params-file`;
# `ros2 param describe /sim_node NAME` tells ranges and units. The physics itself is
# config/sim.yaml of the core library.
/**:
  ros__parameters:
    real_time_factor: 1.0     # simulated s per wall s; 0: as fast as the CPU allows
    fast_chunk: 0.02          # s of simulated time per tick at real_time_factor 0
    step_rate: 100.0          # Hz (wall), physics timer
    # Hz (wall), camera/image_raw; 0: no images. A 256 px image drawn 2 x 2 supersampled
    # (config/camera.yaml) takes about 60 ms on a 2-core CPU, rendered only when the
    # scene moved: 10 Hz leaves the physics most of the time while the arm moves
    camera_rate: 10.0
    joint_state_rate: 50.0    # Hz (wall), joint_states and tf
    seed: 0                   # seed of the initial object pose
    initial_object: "H"       # shape spawned at start-up; "" for none

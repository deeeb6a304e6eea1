# grasp_node's ROS parameters, their defaults (installed to share/fourpin_policy/config/).
# Override with `-p name:=value` or `--params-file`; `method` may change at run time.
/**:
  ros__parameters:
    method: "policy"          # policy | plain_policy | planner
    policy_path: ""           # PPO policy file; "": config/learn.yaml ppo.out
    allow_untrusted_policy: false   # load a policy whose SHA-256 is not its sidecar's
    # the arm's trajectory controller: its action <arm_controller>/follow_joint_trajectory
    arm_controller: "scaled_joint_trajectory_controller"
    motion_timeout: 60.0      # s (wall), limit of each motion or wait
    input_timeout: 2.0        # s (wall), silence of an input that fails the trial
    arrival_timeout: 2.0      # s of cell time after a trajectory's end for the arm to reach
                              # its target (the goal's goal_time_tolerance); later, the
                              # controller reports it held up and the sequence goes on

# grasp_node's ROS parameters, their defaults (installed to share/fourpin_policy/config/).
# Override with `-p name:=value` or `--params-file`; `method` may change at run time.
/**:
  ros__parameters:
    method: "policy"          # policy | plain_policy | planner
    policy_path: ""           # PPO policy file; "": config/learn.yaml ppo.out
    motion_timeout: 60.0      # s (wall), limit of each motion or wait
    input_timeout: 2.0        # s (wall), silence of an input that fails the trial
    arrival_timeout: 2.0      # s (joint_states stamps) after a trajectory's end for the arm
                              # to reach its target; an arm still at its start fails the trial

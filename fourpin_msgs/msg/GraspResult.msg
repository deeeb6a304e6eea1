# Outcome of one executed grasp in the cell (topic fourpin/grasp_result).

std_msgs/Header header         # stamp: when the trial ended; frame_id: world frame
string object_name             # name of the grasped object (shape name or random id)
string method                  # "policy", "plain_policy" (VAE+PPO) or "planner"
fourpin_msgs/Grasp grasp       # the grasp that was executed (frames as in Grasp.msg)
bool held                      # true when the object stayed in the gripper after lifting
bool held_under_disturbance    # true when it also stayed under the disturbance force
bool certified                 # true when it held and its grasp is certified: form closure,
                               # not friction (Disturb.srv certify)
float64 disturbance_n          # N, magnitude of the applied disturbance; 0 when none
float64 planning_time_s        # s, time taken to choose the grasp
bool[4] contacts               # pins f1..f4 touching the object after the close
geometry_msgs/Pose2D object_in_gripper  # the object frame in {G} after the close (x, y m;
                               # theta rad): where the physics left it
bool grasped                   # all four pins touched and the object followed the lift
bool held_any                  # held without force on however many pins (paper's criterion)
bool held_under_disturbance_any  # ... and under the disturbance force
bool reached_closure           # the contacts reached are a first-order form closure
string failure                 # the first stage that failed ("" when all passed)
string safe_stop               # after a trial that did not hold: what was done to leave the
                               # cell safe (arm stopped, object lowered, gripper opened,
                               # retreated), as measured; "" after a held one
bool success                   # true when the trial ran to the end (not: object held)
string message                 # human-readable status or error

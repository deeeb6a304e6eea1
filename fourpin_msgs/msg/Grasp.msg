# One four-pin grasp: gripper parameters, the object's pose in the gripper frame {G}
# and its quality. Same content as `fourpin plan --json`.

# Gripper parameters (m, frame {G}; see GripperCommand.msg)
float64 p1                   # m, |f1 f2|
float64 p2                   # m, |f3 f4|
float64 q                    # m, distance between the palm lines
float64 r                    # m, signed x offset between the mid-points of f1f2 and f3f4

# Object pose in {G}: the object frame's origin and rotation about z
float64 x                    # m, object origin x in {G}
float64 y                    # m, object origin y in {G}
float64 gamma                # rad, object frame rotation about z of {G}

geometry_msgs/Point[4] pins  # m, centres of f1..f4 in the OBJECT frame (z = 0)
float64 pin_radius           # m, radius of the cylindrical pins
float64 gqs                  # grasp quality score (dimensionless, Eq. 5 of the paper)
bool form_closure            # true when the four pins hold the object in form closure
float64 planning_time_s      # s, time taken to find this grasp

"""The PyBullet cell (DIRECT, CPU): UR5e + four-pin gripper + table + extruded objects.

Modules: ``pybullet_world`` (the client wrapper), ``ur5e`` (DH FK, analytic IK,
trajectories), ``gripper`` (the four-pin joints), ``objects`` (extruded columns),
``camera`` (the in-hand top view), ``cell`` (the grasping cell for ROS and evaluators),
``disturbance`` (the Table 1 prototype experiment). Nothing here imports rclpy.
"""

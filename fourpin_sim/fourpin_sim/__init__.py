"""fourpin_sim: the PyBullet grasping cell (UR5e, four-pin gripper, camera) as a ROS 2 node."""

"""ros2lite: a small ros2cli-compatible ``ros2`` command for environments without ros2cli.

Verbs: ``run``, ``service call|list|type``, ``topic list|echo|hz|pub``, ``node list``,
``interface show``. It talks to the ROS graph through rclpy directly (no daemon) and is
independent of the grasping code.
"""

__version__ = "0.1.0"

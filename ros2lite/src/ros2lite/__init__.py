"""ros2lite: a small ros2cli-compatible ``ros2`` command for environments without ros2cli.

Verbs: ``run``, ``node list|info``, ``topic list|info|echo|hz|pub``,
``service list|type|call``, ``action list|info|send_goal``,
``param list|get|set|describe|dump``, ``interface show`` and ``bag record|info``. It
talks to the ROS graph through rclpy directly (no daemon) and is independent of the
grasping code (its own distribution: ros2lite/pyproject.toml).
"""

__version__ = "0.1.0"

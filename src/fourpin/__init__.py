"""fourpin: form-closure grasping with a four-pin parallel gripper (ROS-free core)."""

__version__ = "0.1.0"

"""fourpin_policy: the grasp cell's controller (VAE+PPO policy or planner) as a ROS 2 node."""

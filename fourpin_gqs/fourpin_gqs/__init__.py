"""fourpin_gqs: grasp quality (/gqs) and grasp planning (/plan_grasp) as a ROS 2 node."""

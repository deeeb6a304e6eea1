"""fourpin_ros: the rclpy helpers every fourpin node shares (conversions, node main, processes)."""

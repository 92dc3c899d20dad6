"""ROS nodes of the shared plumbing: hardware_driver, bag_replay, recorder."""

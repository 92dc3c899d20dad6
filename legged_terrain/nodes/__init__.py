"""ROS 2 nodes of legged_terrain: sources, recorder and the all-in-one graph."""

"""ROS 2 nodes of the FROG-I graph: thin adapters around the pure cores of ``frog_terrain``."""

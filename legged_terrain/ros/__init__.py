"""The ROS floor shared by every node: QoS, main(), diagnostics, stamps, sensor readers."""

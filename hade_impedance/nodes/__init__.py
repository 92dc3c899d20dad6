"""ROS 2 nodes of hade_impedance: thin adapters around the pure cores.

``contact_detector``, ``impedance_estimator`` and ``hade_simulator``; see docs/hade_impedance.md.
"""

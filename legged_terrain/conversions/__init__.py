"""The one place for message <-> core conversions.

Each module converts between ROS messages and the plain dataclasses and arrays of the cores
(``hade_impedance``, ``frog_terrain``), so that neither the cores know about messages nor the
nodes about algorithms: ``time`` (stamps), ``sensors`` (JointState, WrenchStamped), and one
module per derived message.
"""

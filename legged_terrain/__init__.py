"""legged_terrain: the ROS 2 side shared by the hade_impedance and frog_terrain cores.

This package holds the cross-cutting plumbing of the graph: QoS profiles (``qos``), message <->
core conversions (``conversions``), diagnostics, the common ``main()`` of every node, the
sources (hardware driver, bag replay, recorder) and the ``legged-terrain`` command line.
The algorithms themselves live in ``hade_impedance`` and ``frog_terrain`` and import no ROS.
"""

__version__ = '0.1.0'
__all__ = ['__version__']

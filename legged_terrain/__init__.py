"""legged_terrain: the graph around the hade_impedance and frog_terrain cores, in layers.

- ``ros`` and ``bag``, the floor: QoS profiles, the node ``main()``, diagnostics, stamps, the
  sensor readers; rosbag2 bags through rosbags and mcap;
- ``gait``: gait adaptation for both robots (a pure core, and its node in ``gait.nodes``);
- ``sources``: hardware driver, bag replay, recorder;
- ``cli``, ``offline``, ``report``, ``graph``: the command line, offline processing, reports,
  and the one description of the graph.

``scripts/check_purity.py`` checks that no module imports from a layer above its own.
"""

__version__ = '0.1.0'
__all__ = ['__version__']

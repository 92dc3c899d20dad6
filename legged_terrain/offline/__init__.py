"""Offline processing: the graph's real nodes over a recorded bag, in one process, no DDS."""

from legged_terrain.offline.process import detect_robot, process

__all__ = ['detect_robot', 'process']

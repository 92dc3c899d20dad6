"""Substrate classification from whole-body interaction dynamics (FROG-I paper, seed 001).

Pure modules (numpy/scipy, no ROS): ``substrates`` (Tab. 1), ``simulator`` (the FROG-I
simulator), ``features`` (eqs. 15-18), ``knn`` (multilevel weighted kNN, eq. 19), ``model``
(the versioned model file), ``dataset`` (CSV I/O), ``cli`` (``legged-terrain classify``) and
``reproduce`` (``legged-terrain reproduce frog``). ROS nodes live in ``frog_terrain.nodes``.
"""

__all__: list[str] = []

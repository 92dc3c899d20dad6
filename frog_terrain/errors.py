"""The one exception base of ``frog_terrain``."""


class FrogTerrainError(ValueError):
    """Invalid input, parameters or files in ``frog_terrain``; the message says what and why."""


__all__ = ['FrogTerrainError']

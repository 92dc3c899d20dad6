"""The one exception base of ``frog_terrain``."""


class FrogTerrainError(ValueError):
    """Invalid input, parameters or files in ``frog_terrain``; the message says what and why."""


class NonFiniteFeaturesError(FrogTerrainError):
    """A feature vector to classify holds NaN or inf."""


__all__ = ['FrogTerrainError', 'NonFiniteFeaturesError']

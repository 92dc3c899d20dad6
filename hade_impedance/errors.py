"""The one exception base of hade_impedance, and its few specialisations."""


class HadeImpedanceError(ValueError):
    """Base of every error raised by hade_impedance (a ``ValueError``)."""


class ConfigError(HadeImpedanceError):
    """A configuration value is out of its range or inconsistent with another."""


class InputFormatError(HadeImpedanceError):
    """Input data (a CSV file, an array) has a wrong shape, missing columns or garbage."""


__all__ = ['ConfigError', 'HadeImpedanceError', 'InputFormatError']

"""One base class for every error the package raises on purpose."""


class ScrewSimError(Exception):
    """Base of all screw_vehicle_sim errors."""


class ConfigError(ScrewSimError, ValueError):
    """A configuration value is missing, of the wrong type or out of its allowed range.

    The message names the field (dotted path) and the allowed range.
    """


class TimestepError(ConfigError):
    """The time step is larger than the stable limit."""


class MeshError(ScrewSimError, ValueError):
    """A triangle mesh is not a valid surface (or its units are implausible)."""


class StateFileError(ScrewSimError, IOError):
    """A checkpoint or bed file is missing, truncated or of an incompatible version."""


class ResultsInUseError(ScrewSimError, RuntimeError):
    """Another campaign process is running on the same results folder."""

"""Project exceptions: a failure a user can cause, with a message that names the cause.

The CLI turns any `LegvisionError` into one line on stderr and exit code 2.
"""


class LegvisionError(Exception):
    """Base class of every error a user can cause."""


class ConfigError(LegvisionError):
    """A configuration file or a command-line value is invalid."""


class KinematicsError(LegvisionError):
    """A pose or a leg vector cannot be reached (stroke, non-convergence, singularity)."""


class VisibilityError(LegvisionError):
    """The camera does not see enough legs."""


class CalibrationError(LegvisionError):
    """A calibration cannot be computed from the data given."""

"""Project exceptions: a failure a user can cause, with a message that names the cause; the exit codes.

The CLI turns any `LegvisionError` into one line on stderr and its `exit_code` (2: refused).
"""

EXIT_REFUSED = 2  # bad input or an impossible request, detected before or while running
EXIT_DIVERGED = 3  # the simulation diverged: stopped, summary.json says "status": "diverged" and why
EXIT_BACKEND_LOST = 4  # the Dask scheduler went away: what was written is kept, rerun to resume
EXIT_INTERRUPTED = 130  # Ctrl-C / SIGINT (128 + 2): what was written is kept


class LegvisionError(Exception):
    """Base class of every error a user can cause."""

    exit_code = EXIT_REFUSED


class ConfigError(LegvisionError):
    """A configuration file or a command-line value is invalid."""


class KinematicsError(LegvisionError):
    """A pose or a leg vector cannot be reached (stroke, non-convergence, singularity)."""


class VisibilityError(LegvisionError):
    """The camera does not see enough legs."""


class CalibrationError(LegvisionError):
    """A calibration cannot be computed from the data given."""


class BackendLostError(LegvisionError):
    """The Dask scheduler went away in the middle of a campaign (what was written is kept: rerun to resume)."""

    exit_code = EXIT_BACKEND_LOST


class RecordingError(LegvisionError):
    """A recording (ROS 2 bag or image folder) is missing data or holds data that cannot be used."""

"""Errors that reach the user as one line (no traceback unless ``--debug``)."""


class SpinidError(Exception):
    """Base class of every error that is the user's input's fault, not a bug.

    The CLI prints ``spinid: error: <message>`` and exits with :attr:`exit_code`.
    Messages name the file, the key/topic/column and what is wrong.
    """

    exit_code = 2


class AirframeError(SpinidError):
    """An airframe or parameter file is missing, malformed or physically invalid."""


class LogError(SpinidError):
    """A flight log cannot be read or lacks what a command needs."""


class IdentificationError(SpinidError):
    """The data cannot support the requested fit."""


class DesignError(SpinidError):
    """A design/sweep request is invalid (e.g. an alpha that cannot hover)."""


class OutputError(SpinidError):
    """An output cannot be written (read-only directory, full disk, name too long, ...)."""


class ResourceError(SpinidError):
    """A request would exceed a stated bound (memory, duration, run count)."""


class SimulationError(SpinidError):
    """A simulated flight diverged (exit 3: the inputs were valid, the flight was not)."""

    exit_code = 3


class OptionError(SpinidError):
    """An option (a command-line flag or the library argument behind it) is not one of its
    choices or is out of range."""

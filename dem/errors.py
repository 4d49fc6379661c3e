"""Error types.  Each stage has its own, so callers can tell them apart."""


class DemError(Exception):
    """Base class of the toolkit's errors."""


class InputError(DemError, ValueError):
    """A parameter is outside its allowed range.  The message names it."""


class OutputError(DemError, OSError):
    """An output location cannot be written."""


class Terminated(BaseException):
    """The process was sent SIGTERM (a batch system's time limit, ``scancel``, ``kill``).  Like
    KeyboardInterrupt it is not a failure of the run: it unwinds the run (LIGGGHTS is stopped,
    the attempt recorded as interrupted) and ends the command with status 143."""

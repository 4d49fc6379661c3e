"""Error types.  Each stage has its own, so callers can tell them apart."""


class DemError(Exception):
    """Base class of the toolkit's errors."""


class InputError(DemError, ValueError):
    """A parameter is outside its allowed range.  The message names it."""


class OutputError(DemError, OSError):
    """An output location cannot be written."""

"""The error type for bad user input.

A :class:`UserError` carries one line that names the offending option or field and
the allowed range. The command line prints it on stderr and exits with status 2,
without a traceback (``ctem --debug`` shows one).
"""


class UserError(ValueError):
    """Bad input from a user: a config field, a command-line option or a file.

    The message is a single line, for example
    ``"surface.pixel_size_m: must be > 0 (got -1.0)"``.
    """

    def __init__(self, message: str):
        message = " ".join(str(message).split())  # always one line
        super().__init__(message)


__all__ = ["UserError"]

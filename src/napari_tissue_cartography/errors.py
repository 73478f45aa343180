"""The package's exceptions and warnings.

Every error the library raises on purpose is a :class:`TissueCartographyError`:

* :class:`InputError` (also a ``ValueError``): bad input -- a malformed file, array or
  parameter. The message names the file or parameter and what was expected. Raised before any
  large allocation.
* :class:`InputFileNotFoundError`, :class:`OutputExistsError`: path errors (also the matching
  ``OSError`` subclasses).
* :class:`ComputationError` (also a ``RuntimeError``): the input was acceptable but a solver or
  a library failed, or the result is not finite.
* :class:`Cancelled`: the user asked a long step to stop.

Anything else that escapes the library is a bug: batch jobs record it with its traceback.
"""

from __future__ import annotations

__all__ = [
    "TissueCartographyError",
    "InputError",
    "InputFileNotFoundError",
    "OutputExistsError",
    "ComputationError",
    "Cancelled",
    "InputWarning",
    "EXPECTED_ERRORS",
]


class TissueCartographyError(Exception):
    """Base class of the errors raised by this package."""


class InputError(TissueCartographyError, ValueError):
    """Bad input: a malformed file, array or parameter.

    The message names the file (or argument), the field and what was expected. Subclasses
    ``ValueError`` so that generic ``except ValueError`` handlers keep working.
    """


class _PathError:
    """Mixin: an :class:`InputError` that is also an ``OSError``, printed as its message."""

    def __init__(self, message: str, path=None):
        super().__init__(message)
        self.filename = None if path is None else str(path)

    def __str__(self) -> str:  # OSError's "[Errno None] ..." form is not wanted here
        return str(self.args[0]) if self.args else ""


class InputFileNotFoundError(_PathError, InputError, FileNotFoundError):
    """The input path does not exist (an :class:`InputError` and a ``FileNotFoundError``)."""


class OutputExistsError(_PathError, InputError, FileExistsError):
    """A writer refused to replace an existing file (pass ``overwrite=True``)."""


class InputWarning(UserWarning):
    """A recoverable problem in an input file (the message names file and line)."""


class ComputationError(TissueCartographyError, RuntimeError):
    """A solver or library failed on acceptable input, or produced a non-finite result.

    The message names the step and, where it helps, what to change (another method, a finer
    mesh). Subclasses ``RuntimeError`` so that generic handlers keep working.
    """


class Cancelled(TissueCartographyError):
    """A long step was cancelled by its caller (a GUI Cancel button, a ``cancel`` callback)."""


# The errors a batch job records as a failed frame without a traceback: the library's own, and
# the documented OS / memory errors of reading and writing files. Anything else is a bug and is
# logged with its traceback.
EXPECTED_ERRORS: tuple[type[BaseException], ...] = (TissueCartographyError, OSError, MemoryError)

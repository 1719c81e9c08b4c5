"""The one exception hierarchy of dmpctl.

Library code raises these; the CLI translates them into one ``Error: ...`` line
and an exit code at a single boundary (``dmpctl.cli.main``).
"""

from __future__ import annotations


class DmpctlError(Exception):
    """Base class of every error dmpctl raises on purpose.

    ``exit_code`` is what the CLI exits with: 1 for bad data or a runtime
    failure, 2 for bad usage, 3 for broken limits (:class:`LimitsExceeded`).
    """

    exit_code = 1


class DataError(DmpctlError):
    """Input data (a demonstration, a goals file, ...) is malformed."""


class LibraryError(DmpctlError):
    """The HDF5 primitive library is unreadable, malformed or inconsistent."""


class NotFoundError(LibraryError):
    """A named primitive or task is not in the library."""


class UsageError(DmpctlError):
    """The caller asked for something that cannot be done as asked (exit 2)."""

    exit_code = 2


class LimitsExceeded(DmpctlError):
    """Some runs broke a velocity or acceleration limit (exit 3).

    The job ran to the end; the command line keeps no output file of it (unless
    asked to keep them), so that a Makefile rule that broke a limit runs again.
    """

    exit_code = 3


class DmpctlWarning(UserWarning):
    """Something is usable but probably not what the user wants (printed as ``Warning:``)."""


class DmpctlNote(UserWarning):
    """How input was read, when it was not as written: a unit converted, columns left out.

    Raised through :func:`warnings.warn` like :class:`DmpctlWarning`; printed as ``Note:``.
    """

"""The version of dmpctl (one place: the package, the library records and the workers read it)."""

__version__ = "0.1.0"

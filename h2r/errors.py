"""The root exception of the ``h2r`` package."""


class H2RError(Exception):
    """A user-facing error: its message is one line that says what is wrong and how to fix it."""

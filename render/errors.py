"""The root exception of the ``render`` package."""


class RenderError(Exception):
    """Bad input to, or failure of, rendering; the message says what and how to fix it."""

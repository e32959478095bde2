"""The root exception of the ``retarget`` package."""


class RetargetError(Exception):
    """Bad input to, or failure of, retargeting; the message says what and how to fix it."""

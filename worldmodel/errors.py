"""The root exception of the ``worldmodel`` package."""


class WorldModelError(Exception):
    """Bad input to, or failure of, the world model; the message says what and how to fix it."""

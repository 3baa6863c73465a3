"""Errors that the CLI reports as one clear line (file/field and problem) instead of a traceback."""


class UserError(ValueError):
    """Bad input from the user: a missing file, a corrupt image, an out-of-range config value."""

"""Errors a user can cause and fix: the CLI prints them without a traceback."""


class UserError(ValueError):
    """Bad input from a user (unknown scenario, malformed file, point out of the area...)."""

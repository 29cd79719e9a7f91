"""Errors that the command line reports as a one-line message with exit status 2."""


class CommandError(Exception):
    """Bad input to a command: the message names what is wrong (file, field, value)."""

    exit_status = 2

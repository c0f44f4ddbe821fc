"""Errors sysid reports to the user (the CLI prints them without a traceback, exit code 2)."""


class SysidError(Exception):
    """A problem with the user's input, already phrased for them."""


class LogError(SysidError):
    """A log that cannot be used: names the file and, where it applies, the row."""


class DataError(SysidError):
    """Logs that are fine one by one but cannot identify what was asked for."""

"""Errors that carry a one-line message for the user.

Every error caused by bad input (a file, a command-line value, an unreachable point) is a
``LiftpathError``; the command line prints its message on one line and exits with status 2.
"""


class LiftpathError(ValueError):
    """Bad input, explained in one line."""


class SiteError(LiftpathError):
    """A site file or Site object that is malformed or physically impossible."""


class UnreachableError(LiftpathError):
    """A point that a crane's hook cannot reach."""

"""The one error type the command line turns into a single clear message."""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(ValueError):
    """Bad input from the user (a file, a parameter, a limit): the message names the input and
    the problem. Library errors that are the user's fault derive from or are wrapped in this."""

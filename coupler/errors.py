"""Errors a user can act on: each message names the file or key and says what to do."""


class RunError(RuntimeError):
    """A run cannot start or continue; the message says why and what to do."""

"""The one exception type for mistakes a user can fix (bad task name, bad file, ...).

The CLI turns it into a one-line message and exit code 2; library callers can catch it.
"""


class DgailError(Exception):
    """A user-facing error: the message says what was wrong and what was expected."""

"""The one exception type for mistakes a user can fix (bad files, bad parameters)."""


class UserError(Exception):
    """A one-line message naming the file or parameter and the problem; the CLI prints it
    without a traceback and exits with status 2."""

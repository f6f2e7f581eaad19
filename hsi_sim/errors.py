"""User-facing errors: a mistake in the user's input, reported as one line (CLI exit code 2)."""


class UserError(Exception):
    """Bad input from the user (shape, file, value). The message names the problem and the fix."""

"""User-facing errors: a mistake in the user's input, reported as one line (CLI exit code 2)."""


class UserError(Exception):
    """Bad input from the user (shape, file, value). The message names the problem and the fix."""


class InputError(UserError, ValueError):
    """A user's input file that cannot be read as what it claims to be (a BVH clip, ...): a
    UserError for the CLI, still a ValueError for library callers that catch those."""


class MissingInput(UserError, FileNotFoundError):
    """A file or folder the user named (or pointed an environment variable at) is not there: a
    UserError for the CLI, still a FileNotFoundError for library callers."""

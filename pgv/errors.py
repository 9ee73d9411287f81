"""Exceptions that the command line turns into one line on stderr and an exit code.

Exit codes (design §11): 0 success, 1 an input failed, 2 usage error, 130 interrupted.
"""


class PgvError(Exception):
    """A failure to report to the user as one line, without a traceback."""

    exit_code = 1


class InputError(PgvError):
    """An input (video, run folder, truth file, output location) could not be used: exit 1."""

    exit_code = 1


class UsageError(PgvError):
    """The command line or config file asks for something invalid: exit 2."""

    exit_code = 2


class Interrupted(PgvError):
    """The run was stopped by SIGINT or SIGTERM: exit 130."""

    exit_code = 130

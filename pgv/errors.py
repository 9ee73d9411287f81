"""Exceptions that the command line turns into one line on stderr and an exit code.

Exit codes (design §11): 0 success, 1 an input failed, 2 usage error, 130 interrupted.
"""


def printable(text: str) -> str:
    """``text`` as valid UTF-8 for a message, a label or a table: a file name's bytes that are not UTF-8 (a Latin-1
    ``caf\\xe9.mp4``, held by Python as lone surrogates) become ``\\xe9`` escapes; other text is unchanged."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        try:
            return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
        except UnicodeEncodeError:  # surrogates that are not escaped bytes
            return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return text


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

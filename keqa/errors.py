"""The errors keqa reports to a user: a message and, where there is one, what to do about it.

The CLI prints these as one clear line and exits non-zero; anything else is a bug.
"""


class KeqaError(Exception):
    """An error with a message meant for the user."""

    exit_code = 1

    def __init__(self, message: str, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return self.message if not self.hint else f"{self.message}\n  hint: {self.hint}"


class DatabaseUnavailable(KeqaError):
    """The PostgreSQL server cannot be reached or started."""

    exit_code = 3


class DataMissing(KeqaError):
    """A source data file is not where keqa looks for it."""

    exit_code = 4


class BadInput(KeqaError):
    """A value given by the user cannot be used."""

    exit_code = 2

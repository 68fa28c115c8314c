"""User-facing errors: the CLI prints their message on one line and exits with code 2."""


class UserError(Exception):
    """Bad input from a user (a file, a field, a value); the message names what is wrong."""


class IntegrityError(UserError):
    """Stored data failed verification (a checksum, a size, a missing member)."""

"""Errors every command may raise, kept at the bottom of the package so that any module can import
them without importing the CLI."""


class UsageError(Exception):
    """Bad input from the user: `symrl.cli.main` prints it as one line, exit status 2."""

"""The one error type for user mistakes."""


class ClapviewError(Exception):
    """A mistake the user can act on: bad input, a missing tool, an unwritable path.

    The CLI turns it into one line on stderr and exit code 2.
    """

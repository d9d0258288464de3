"""The one error type for user mistakes, and the one line it becomes."""


class ClapviewError(Exception):
    """A mistake the user can act on: bad input, a missing tool, an unwritable path.

    The CLI turns it into one line on stderr and exit code 2.
    """


class FileSystemError(ClapviewError):
    """A write the file system refused: full, over quota, read-only, or failing (ENOSPC,
    EDQUOT, EROFS, EIO). What was written before it stands; the command that met it says
    what was saved and how to go on."""


def error_line(error):
    """The one line a user mistake prints: clapview's prefix, no line breaks inside."""
    message = " ".join(str(error).split())
    return f"clapview: error: {message.removeprefix('clapview: error: ')}"

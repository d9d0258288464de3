"""Writing files so that a failure never leaves a damaged or half-written one."""

import os
import tempfile
from pathlib import Path

from clapview.errors import ClapviewError


def write_atomic(path, data):
    """Write bytes to path through a synced temporary file in the same folder, then rename."""
    path = Path(path)
    try:
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    except OSError as error:
        raise ClapviewError(f"cannot write {path}: {error.strerror}") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise

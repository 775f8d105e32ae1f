"""Atomically written files, their modes, and numpy values in JSON.

tempfile.mkstemp / mkdtemp create private entries (0600 / 0700) on purpose; a run directory's files are
ordinary user files, so before the final rename they get the mode a plain open()/mkdir would have given
them (0666 / 0777 less the umask), like everything else in the run directory.
"""

from __future__ import annotations

import os


def _umask() -> int:
    # os.umask both sets and returns: read it by setting it back at once.
    mask = os.umask(0)
    os.umask(mask)
    return mask


def as_plain_file(path: str) -> None:
    """Give `path` (made by mkstemp) the mode of a newly created ordinary file."""
    os.chmod(path, 0o666 & ~_umask())


def as_plain_dir(path: str) -> None:
    """Give `path` (made by mkdtemp) the mode of a newly created ordinary folder."""
    os.chmod(path, 0o777 & ~_umask())


def write_atomic(path: str | os.PathLike, data: str | bytes) -> None:
    """Write `data` to `path` through a temporary sibling renamed over it: a failure (a full disk, a
    folder one cannot write) leaves the old file as it was and no temporary behind."""
    import tempfile

    path = os.fspath(path)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=os.path.dirname(os.path.abspath(path)))
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())  # on disk before the rename, as kick_engine::atomic does
        as_plain_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def json_default(o):
    """`json.dumps(..., default=json_default)`: numpy scalars and arrays as plain numbers and lists."""
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"config value of type {type(o).__name__} is not JSON-serialisable")

"""One writer per output folder (design §8, §11): an OS lock on a hidden file inside the folder.

A run folder, and a batch's output folder, is written by one process at a time. :func:`hold_folder` takes an
exclusive ``flock`` on ``FOLDER/.pgv.lock`` without waiting; the lock belongs to the open file, so it dies with
the process that holds it (a killed run leaves no stale lock to clear by hand). The lock file itself stays: removing
it would let a third process lock a new file while a second still holds the old one. A second writer is refused with
one :class:`pgv.errors.InputError` sentence, before it writes anything: it only opens the lock file that the holder
made, and leaves it as it is (the holder writes nothing into it either).
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path

from pgv.errors import InputError

__all__ = ["LOCK_NAME", "hold_folder"]

#: Name of the lock file inside a locked folder (hidden: never searched as a video, never listed as an output).
LOCK_NAME = ".pgv.lock"

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no advisory locks, one writer is the user's affair
    fcntl = None  # type: ignore[assignment]


@contextlib.contextmanager
def hold_folder(folder: str | os.PathLike[str], what: str = "output folder") -> Iterator[Path]:
    """Create ``folder`` if needed and hold its lock within the block.

    Parameters
    ----------
    folder : path
        The folder to own: a run folder or a batch's output folder.
    what : str
        What the folder is, for the error message (``"run folder"``).

    Yields
    ------
    Path
        ``folder``.

    Raises
    ------
    InputError
        If another process holds the folder, or the folder or its lock file cannot be created.
    """
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise InputError(f"output {path} exists and is not a folder")
    created = [p for p in (path, *path.parents) if not p.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except OSError as exc:
        _take_back(path, created)
        raise InputError(f"cannot write to {what} {path}: {exc.strerror or exc}") from None
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise InputError(f"cannot lock {what} {path}: {exc.strerror or exc}") from None
                raise InputError(f"{what} {path} is being written by another pgv process; "
                                 "wait for it to finish, or choose another folder") from None
        yield path
    finally:
        _take_back(path, created)  # still locked: no other process can be writing there
        os.close(fd)  # releases the lock


def _take_back(path: Path, created: list[Path]) -> None:
    """Remove the folders made for the lock if nothing but the lock file was written in them."""
    if not created:
        return
    with contextlib.suppress(OSError):
        if [p.name for p in path.iterdir()] == [LOCK_NAME]:
            (path / LOCK_NAME).unlink()
        for folder in created:  # innermost first; stops at the first that is not empty
            folder.rmdir()


"""Atomic file writes: a file appears under its final name only when it is complete.

Each writer writes to a temporary file in the destination folder, flushes and fsyncs it, then renames it
over the final name (``os.replace`` is atomic on POSIX within one file system). A crash or interruption
leaves at most a ``.*.tmp`` file, never a half-written file under the final name.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

__all__ = [
    "atomic_path",
    "atomic_write",
    "remove_debris",
    "temporary_beside",
    "write_bytes_atomic",
    "write_text_atomic",
]


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


#: Names :func:`temporary_beside` gives: ``.NAME.`` + mkstemp's 8 random characters + ``.tmp`` and an extension.
_TEMPORARY = re.compile(r"\..+\.[A-Za-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?")


def remove_debris(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files of writers that died (SIGKILL, power loss) from ``folder``; the paths removed.

    Only for a folder the caller owns (:func:`pgv.lock.hold_folder`): a live writer's temporary file looks the same.
    """
    removed = []
    with contextlib.suppress(FileNotFoundError, NotADirectoryError):
        for entry in os.scandir(folder):
            if entry.is_file(follow_symlinks=False) and _TEMPORARY.fullmatch(entry.name):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def temporary_beside(path: str | os.PathLike[str], suffix: str = "") -> tuple[int, Path]:
    """Create a new hidden file beside ``path`` (``.NAME.XXXX.tmp<suffix>``): its descriptor and its path.

    The name is unique to this call (``mkstemp``), so two processes writing the same file never share a temporary
    file; the file gets the permissions a plain ``open`` would give it. If anything fails, or an interrupt is acted
    on, before the descriptor and path are returned, the file is removed again; a caller removes it from then on,
    so it opens its ``try`` right after this call, before any other call.
    """
    final = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=f".tmp{suffix}", dir=final.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600
        return fd, Path(tmp_name)
    except BaseException:  # an error, or an interrupt acted on here: the caller never gets the file to remove
        os.close(fd)
        os.unlink(tmp_name)
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block succeeds.

    For writers that need a file name (video encoders). On error the temporary file is removed.
    ``suffix`` ends the temporary name (``.dive.mp4.XXXX.tmp.mp4``), since such writers choose the
    container from the extension.
    """
    final = Path(path)
    fd, tmp = temporary_beside(final, suffix)
    try:  # from the first call on: an interrupt acted on in os.close leaves no file either
        os.close(fd)
        yield tmp
        os.replace(tmp, final)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w", **open_kwargs: object) -> Iterator[IO]:
    """Open a temporary file for writing; fsync and rename it onto ``path`` when the block succeeds."""
    with atomic_path(path) as tmp, open(tmp, mode, **open_kwargs) as fh:  # type: ignore[call-overload]
        yield fh
        fh.flush()
        os.fsync(fh.fileno())


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` newlines) to ``path`` atomically."""
    with atomic_write(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)

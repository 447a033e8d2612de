"""Writing the files a user cares about without ever leaving half of one behind."""
import errno
import os
import tempfile
from pathlib import Path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` so that readers see the old file or the new one, never a mix.

    A temp file in the same directory is written, flushed to disk and renamed
    over `path` (rename is atomic on POSIX); the directory is synced so the
    rename itself survives a power cut.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def publish_file(tmp: str | os.PathLike, path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Give the finished file `tmp` (in `path`'s directory) its name `path`, atomically, and sync the directory.

    Without `overwrite` an existing `path` is never replaced, not even one that appeared while `tmp` was being
    written (link() refuses it): FileExistsError, and `tmp` is kept.
    """
    tmp, path = Path(tmp), Path(path)
    if overwrite:
        os.replace(tmp, path)
    else:
        try:
            os.link(tmp, path)
        except FileExistsError:
            raise FileExistsError(f"{path} exists: not overwritten; the new file is kept as {tmp}") from None
        tmp.unlink()
    fsync_dir(path.parent)
    return path


def append_line_durable(path: str | os.PathLike, line: str) -> None:
    """Append one whole line to `path` and sync it, so a kill -9 never loses earlier rows.

    One `write` of a single line on an O_APPEND descriptor lands whole at the
    end of the file; fsync makes it survive a crash of the machine too.
    """
    if not line.endswith("\n"):
        line += "\n"
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        data = line.encode()
        size = os.fstat(fd).st_size
        written = os.write(fd, data)
        if written != len(data):  # a full disk can take part of a write without an error: undo the torn line
            os.ftruncate(fd, size)
            raise OSError(errno.ENOSPC, f"short write ({written} of {len(data)} bytes), undone", str(path))
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)

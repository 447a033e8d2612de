"""One graph per data file: an exclusive lock on a sibling `.lock` file, held while the node runs (no ROS).

Two graphs that share the default data directory (two ROS domains, two users of one account) would
interleave their episodes in one crash log and fight over one checkpoint. The node that writes a file
holds `<file>.lock` (fcntl.flock, released by the kernel when the process dies, even by kill -9); a
second one refuses to start with one line naming the file and the holder. msg_notes/faults.md.
"""
import fcntl
import os
from pathlib import Path


class FileInUseError(ValueError):
    """Another process holds the file's lock (a ValueError: node_runner refuses the start in one line)."""

    def __init__(self, message: str, holder: str):
        super().__init__(message)
        self.holder = holder  # what the holder wrote into the lock file: "<owner> pid N, ROS_DOMAIN_ID D"


class FileLock:
    def __init__(self, path: Path, owner: str):
        self.path = Path(path)
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self._fd: int | None = None
        try:
            self.lock_path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:
            # A read-only directory: nothing can write the file there, so no second graph can corrupt it;
            # lock the file itself when it exists (flock needs no write access) and let the writer report.
            self.lock_path = self.path
            try:
                fd = os.open(self.path, os.O_RDONLY)
            except OSError:
                return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip() if self.lock_path != self.path else ""
            os.close(fd)
            holder = holder or "holder unknown"
            raise FileInUseError(f"{self.path}: in use by another graph ({holder}; lock {self.lock_path}); give this "
                                 f"graph its own file or QPICAR_DATA_DIR", holder) from None
        if self.lock_path != self.path:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{owner} pid {os.getpid()}, ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')}".encode(),
                      0)
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the last descriptor releases the flock
            self._fd = None

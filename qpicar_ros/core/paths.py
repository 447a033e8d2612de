"""Where the nodes keep what they write by default: never the install space."""
import errno
import os
from pathlib import Path


def user_data_dir() -> Path:
    """$QPICAR_DATA_DIR, else $XDG_DATA_HOME/qpicar_ros (default ~/.local/share/qpicar_ros): crash logs, checkpoints."""
    base = os.environ.get("QPICAR_DATA_DIR") or os.path.join(
        os.environ.get("XDG_DATA_HOME") or os.path.expanduser("~/.local/share"), "qpicar_ros"
    )
    return Path(base)


CRASH_LOG_NAME = "crash_log.csv"


def in_data_dir(configured: str, default_name: str) -> Path:
    """The configured path, or `default_name` in the user data dir when none is configured (an empty string)."""
    return Path(configured) if configured else user_data_dir() / default_name


def checkpoint_file(configured: str, default_name: str) -> str:
    """in_data_dir's checkpoint path; a folder is refused (else "no such checkpoint file", its lock beside it)."""
    path = in_data_dir(configured, default_name)
    if path.is_dir():
        raise ValueError(f"{path}: a folder, not a checkpoint file; name a file in it, e.g. "
                         f"checkpoint:={path / default_name}")
    return str(path)


def refuse_unwritable(checkpoint: str) -> None:
    """A learning agent whose checkpoint folder cannot be written refuses to start (issue 22: in a read-only data
    dir it used to learn for hours, fail every autosave and lose it all at the exit)."""
    folder = Path(checkpoint).parent
    if folder.is_dir() and not os.access(folder, os.W_OK):
        code = errno.EROFS if os.statvfs(folder).f_flag & os.ST_RDONLY else errno.EACCES
        raise OSError(code, f"{os.strerror(code)}: the checkpoint cannot be saved there (learn=true); give "
                      "checkpoint:= a writable file (or QPICAR_DATA_DIR a writable folder), or learn:=false",
                      checkpoint)

"""Where the nodes keep what they write by default: never the install space."""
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

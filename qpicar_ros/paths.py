"""Where the nodes keep what they write by default: never the install space."""
import os
from pathlib import Path


def user_data_dir() -> Path:
    """$QPICAR_DATA_DIR, else $XDG_DATA_HOME/qpicar_ros (default ~/.local/share/qpicar_ros): crash logs, checkpoints."""
    base = os.environ.get("QPICAR_DATA_DIR") or os.path.join(
        os.environ.get("XDG_DATA_HOME") or os.path.expanduser("~/.local/share"), "qpicar_ros"
    )
    return Path(base)

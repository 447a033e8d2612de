"""Files of this process that could not be written: a failed final save must not end in exit code 0.

Writers (the crash log, the checkpoint) mark a path when a write fails and clear it when a later
write succeeds; node_runner reports whatever is still marked when a node ends and exits 1.
No imports beyond the standard library, so node_runner can ask without importing torch.
"""
import os

_unsaved: dict[str, str] = {}  # path -> why its latest content is not on disk


def mark(path: str | os.PathLike, reason: str) -> None:
    _unsaved[str(path)] = reason


def clear(path: str | os.PathLike) -> None:
    _unsaved.pop(str(path), None)


def pending() -> dict[str, str]:
    """{path: reason} of every file whose latest content is not on disk."""
    return dict(_unsaved)

"""Checkpoint files: a Q-table as plain .npz, a DQN as a torch state_dict file; both with one metadata record.

Neither format can execute code on load: numpy reads with allow_pickle=False (the metadata is a
JSON string in a unicode array), torch with weights_only=True. Writes are atomic (temp file,
fsync, rename). A file is only replaced when it belongs to the same run (`run_id` in its
metadata) or the caller passes overwrite=True; anything unreadable or foreign is refused and
left untouched.
"""
import io
import json
import os
from pathlib import Path

import numpy as np
import torch

from qpicar_ros.atomic_io import atomic_write_bytes

FORMAT = "qpicar_ros.checkpoint"
FORMAT_VERSION = 1
KINDS = ("qtable", "dqn")


class CheckpointError(ValueError):
    """A checkpoint that cannot be used here; the message names the file and the reason."""


def save(path: str | os.PathLike, kind: str, metadata: dict, payload: dict, overwrite: bool = False) -> None:
    """Write a checkpoint atomically. `payload`: {"q": ndarray} for qtable, state_dicts for dqn."""
    path = Path(path)
    metadata = {"format": FORMAT, "format_version": FORMAT_VERSION, "kind": kind, **metadata}
    if path.exists() and not overwrite:
        _check_same_run(path, metadata.get("run_id"))
    buf = io.BytesIO()
    if kind == "qtable":
        np.savez(buf, metadata=np.array([json.dumps(metadata)]), q=np.asarray(payload["q"], dtype=np.float64))
    elif kind == "dqn":
        torch.save({"metadata": json.dumps(metadata), **payload}, buf)
    else:
        raise ValueError(f"unknown checkpoint kind {kind!r}")
    atomic_write_bytes(path, buf.getvalue())


def load(path: str | os.PathLike, kind: str | None = None) -> tuple[dict, dict]:
    """(metadata, payload) of a checkpoint; CheckpointError if it is not one, or not of `kind`."""
    path = Path(path)
    metadata, payload = _read(path)
    if metadata.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a qpicar_ros checkpoint (format {metadata.get('format')!r})")
    if metadata.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format version {metadata.get('format_version')!r}, this code reads {FORMAT_VERSION}"
        )
    if kind is not None and metadata.get("kind") != kind:
        raise CheckpointError(f"{path}: holds a {metadata.get('kind')!r} checkpoint, expected {kind!r}")
    return metadata, payload


def _read(path: Path) -> tuple[dict, dict]:
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    errors = []
    try:
        with np.load(path, allow_pickle=False) as data:
            if "metadata" in data.files and "q" in data.files:
                return _parse(path, str(data["metadata"][0])), {"q": data["q"].copy()}
            errors.append(f"npz without metadata/q arrays ({', '.join(data.files) or 'empty'})")
    except Exception as e:  # noqa: BLE001 - any failure means "not this format"; the message says why
        errors.append(f"not an npz file ({type(e).__name__}: {e})")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001
        errors.append(f"not a torch weights file ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})")
    else:
        if isinstance(data, dict) and isinstance(data.get("metadata"), str):
            payload = {k: v for k, v in data.items() if k != "metadata"}
            return _parse(path, data["metadata"]), payload
        errors.append("torch file without a metadata record")
    raise CheckpointError(f"{path}: not a qpicar_ros checkpoint: " + "; ".join(errors))


def _parse(path: Path, text: str) -> dict:
    try:
        metadata = json.loads(text)
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path}: metadata is not JSON ({e})") from None
    if not isinstance(metadata, dict):
        raise CheckpointError(f"{path}: metadata is not a JSON object")
    return metadata


def _check_same_run(path: Path, run_id: str | None) -> None:
    try:
        existing, _ = load(path)
    except CheckpointError as e:
        raise CheckpointError(f"refusing to overwrite {path}: it is not a checkpoint of this run ({e})") from None
    if existing.get("run_id") != run_id:
        raise CheckpointError(
            f"refusing to overwrite {path}: it belongs to run {existing.get('run_id')!r}, not {run_id!r} "
            "(pass overwrite to replace it, or choose another checkpoint path)"
        )

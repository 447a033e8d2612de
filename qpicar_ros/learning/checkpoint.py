"""Checkpoint files: a Q-table or a policy search's distribution as plain .npz, a DQN as a torch state_dict file;
each with one metadata record.

Neither format can execute code on load: numpy reads with allow_pickle=False (the metadata is a
JSON string in a unicode array), torch with weights_only=True (and torch_file, for a greedy DQN without torch,
resolves no global but tensors' and OrderedDict). Writes are atomic (temp file,
fsync, rename). Loading checks the values too (`check_values`): every number of the payload must be
finite and every counter of the metadata a whole number in 0..MAX_COUNTER, so a damaged file is
refused with one line naming the file and the field instead of steering the car by NaN. A file is
only replaced when it belongs to the same run (`run_id` in its metadata) or the caller passes
overwrite=True; anything unreadable or foreign is refused and left untouched.
"""
import io
import json
import os
import sys
from pathlib import Path

import numpy as np

from qpicar_ros.core import unsaved
from qpicar_ros.core.atomic_io import atomic_write_bytes
from qpicar_ros.learning import torch_file

FORMAT = "qpicar_ros.checkpoint"
FORMAT_VERSION = 1
KINDS = ("qtable", "dqn", "policy")
NPZ_KINDS = ("qtable", "policy")  # payload: float arrays by name
COUNTERS = ("episode", "steps", "learn_steps")  # metadata fields that count something: whole numbers >= 0
# No run makes more: 10^12 control steps at 10 Hz are 3,000 years. Larger means a damaged or hand-made file.
MAX_COUNTER = 10**12


class CheckpointError(ValueError):
    """A checkpoint that cannot be used here; the message names the file and the reason."""


class KindMismatch(CheckpointError):
    """A checkpoint of another kind than asked: `found` is its kind, so the caller can name the setting that fits."""

    def __init__(self, message: str, found):
        super().__init__(message)
        self.found = found


def save(path: str | os.PathLike, kind: str, metadata: dict, payload: dict, overwrite: bool = False) -> None:
    """Write a checkpoint atomically. `payload`: {"q": ndarray} for qtable, {"mean", "std"} for policy,
    state_dicts for dqn."""
    path = Path(path)
    try:
        _save(path, kind, metadata, payload, overwrite)
    except Exception as err:
        unsaved.mark(path, f"checkpoint not saved ({err})")
        raise
    unsaved.clear(path)


def _save(path: Path, kind: str, metadata: dict, payload: dict, overwrite: bool) -> None:
    metadata = {"format": FORMAT, "format_version": FORMAT_VERSION, "kind": kind, **metadata}
    if path.exists() and not overwrite:
        _check_same_run(path, metadata.get("run_id"))
    buf = io.BytesIO()
    if kind in NPZ_KINDS:
        np.savez(buf, metadata=np.array([json.dumps(metadata)]),
                 **{name: np.asarray(values, dtype=np.float64) for name, values in payload.items()})
    elif kind == "dqn":
        import torch  # only a DQN's file needs it (seconds of import)

        torch.save({"metadata": json.dumps(metadata), **payload}, buf)
    else:
        raise ValueError(f"unknown checkpoint kind {kind!r}")
    atomic_write_bytes(path, buf.getvalue())


def load(path: str | os.PathLike, kind: str | None = None, tensors: bool = True) -> tuple[dict, dict]:
    """(metadata, payload) of a checkpoint; CheckpointError if it is not one, or not of `kind`. tensors=False: a
    DQN's file is read without importing torch where torch_file can read it (its tensors as numpy arrays)."""
    path = Path(path)
    metadata, payload = _read(path, tensors)
    if metadata.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a qpicar_ros checkpoint (format {metadata.get('format')!r})")
    if metadata.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format version {metadata.get('format_version')!r}, this code reads {FORMAT_VERSION}"
        )
    if kind is not None and metadata.get("kind") != kind:
        found = metadata.get("kind")
        raise KindMismatch(f"{path}: holds a {found!r} checkpoint, expected {kind!r}", found)
    check_values(path, metadata, payload)
    return metadata, payload


def check_values(path, metadata: dict, payload: dict) -> None:
    """CheckpointError naming `path` and the field: a counter that is not a whole number in 0..MAX_COUNTER,
    a non-finite epsilon, or a NaN/inf anywhere in the payload (Q-table, network weights, optimizer state)."""
    for name in COUNTERS:
        if name not in metadata:
            continue
        value = metadata[name]
        if isinstance(value, bool) or not isinstance(value, int):
            raise CheckpointError(f"{path}: field {name!r} = {value!r} is not a whole number")
        if not 0 <= value <= MAX_COUNTER:
            raise CheckpointError(f"{path}: field {name!r} = {value} is outside 0..{MAX_COUNTER}")
    epsilon = metadata.get("epsilon", 0.0)
    if isinstance(epsilon, bool) or not isinstance(epsilon, int | float) or not np.isfinite(epsilon):
        raise CheckpointError(f"{path}: field 'epsilon' = {epsilon!r} is not a finite number")
    for name, values in _arrays(payload):
        bad = int(np.size(values) - np.count_nonzero(np.isfinite(values)))
        if bad:
            raise CheckpointError(f"{path}: field {name!r} holds {bad} non-finite value(s) (NaN or inf)")


def _arrays(tree, prefix: str = ""):
    """(dotted name, ndarray) of every numeric array or tensor in a nested payload (state_dicts included)."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _arrays(value, f"{prefix}{key}.")
    elif isinstance(tree, list | tuple):
        for i, value in enumerate(tree):
            yield from _arrays(value, f"{prefix}{i}.")
    elif "torch" in sys.modules and isinstance(tree, sys.modules["torch"].Tensor):  # no tensor without torch
        if tree.is_floating_point():
            yield prefix.rstrip("."), tree.detach().cpu().numpy()
    elif isinstance(tree, np.ndarray):
        if np.issubdtype(tree.dtype, np.floating):
            yield prefix.rstrip("."), tree
    elif isinstance(tree, float):
        yield prefix.rstrip("."), np.float64(tree)


def _read(path: Path, tensors: bool = True) -> tuple[dict, dict]:
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    errors = []
    try:
        with np.load(path, allow_pickle=False) as data:
            if "metadata" in data.files and len(data.files) > 1:
                return _parse(path, str(data["metadata"][0])), {k: data[k].copy() for k in data.files
                                                                if k != "metadata"}
            errors.append(f"npz without metadata and payload arrays ({', '.join(data.files) or 'empty'})")
    except Exception as e:  # noqa: BLE001 - any failure means "not this format"; the message says why
        errors.append(f"not an npz file ({type(e).__name__}: {e})")
    if not tensors:
        try:
            return _metadata_and_payload(path, torch_file.read(path), errors)
        except torch_file.Unsupported:
            pass  # torch.load below reads it, or says why not
    import torch  # not an npz: a DQN's file, the only kind that needs it

    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001
        errors.append(f"not a torch weights file ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})")
    else:
        return _metadata_and_payload(path, data, errors)
    raise CheckpointError(f"{path}: not a qpicar_ros checkpoint: " + "; ".join(errors))


def _metadata_and_payload(path: Path, data, errors: list[str]) -> tuple[dict, dict]:
    """A torch file's saved dict split into its metadata and payload; CheckpointError without a metadata record."""
    if isinstance(data, dict) and isinstance(data.get("metadata"), str):
        return _parse(path, data["metadata"]), {k: v for k, v in data.items() if k != "metadata"}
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

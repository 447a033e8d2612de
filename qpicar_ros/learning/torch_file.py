"""A torch.save file of tensors read into numpy arrays without importing torch (issue 23: a greedy DQN
evaluation pays no torch import, seconds on a 2-core machine).

    payload = read(path)          # the saved object, each tensor a numpy array; Unsupported: not this subset

torch.save writes a zip: <root>/data.pkl, a pickle whose tensors point at raw storages <root>/data/<key>, and
<root>/byteorder. This reads the subset a checkpoint holds (dicts, OrderedDicts, lists, tuples, strings, numbers
and dense CPU tensors of the storage types below) and refuses everything else with Unsupported, so the caller can
hand the file to torch.load: like torch.load(weights_only=True) it resolves no other global, so it runs no code.
The arrays hold the storages' bytes as they are: the same values torch.load gives.
"""
import pickle
import zipfile
from collections import OrderedDict
from pathlib import Path

import numpy as np

# torch's legacy storage classes (what torch.save names in the pickle) -> their element type.
STORAGE_DTYPES = {"DoubleStorage": "f8", "FloatStorage": "f4", "HalfStorage": "f2", "LongStorage": "i8",
                  "IntStorage": "i4", "ShortStorage": "i2", "CharStorage": "i1", "ByteStorage": "u1",
                  "BoolStorage": "?"}


class Unsupported(ValueError):
    """Not a torch zip file of the subset read here (the message says what)."""


class _StorageType(str):
    """A storage class named in the pickle: its numpy dtype code."""


def read(path: str | Path):
    """The object saved in `path`, its tensors as numpy arrays (C-contiguous copies)."""
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as e:
        raise Unsupported(f"not a torch zip file ({e})") from None
    with archive:
        pickles = [n for n in archive.namelist() if n.endswith("/data.pkl") and n.count("/") == 1]
        if len(pickles) != 1:
            raise Unsupported("no single <root>/data.pkl in the zip")
        root = pickles[0][: -len("data.pkl")]
        names = set(archive.namelist())
        order = archive.read(f"{root}byteorder").decode() if f"{root}byteorder" in names else "little"
        if order not in ("little", "big"):
            raise Unsupported(f"byte order {order!r}")
        unpickler = _Unpickler(archive, root, "<" if order == "little" else ">", archive.open(pickles[0]))
        try:
            return unpickler.load()
        except (pickle.UnpicklingError, KeyError, TypeError, ValueError, EOFError) as e:
            raise Unsupported(f"unreadable pickle ({type(e).__name__}: {e})") from None


class _Unpickler(pickle.Unpickler):
    def __init__(self, archive: zipfile.ZipFile, root: str, byte_order: str, file):
        super().__init__(file)
        self.archive, self.root, self.byte_order = archive, root, byte_order
        self.storages: dict[str, np.ndarray] = {}

    def find_class(self, module: str, name: str):
        if (module, name) == ("collections", "OrderedDict"):
            return OrderedDict
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if module == "torch" and name in STORAGE_DTYPES:
            return _StorageType(STORAGE_DTYPES[name])
        raise Unsupported(f"global {module}.{name}")

    def persistent_load(self, pid):
        """('storage', storage type, key, location, numel) -> the storage's elements, one flat array per key."""
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"
                and isinstance(pid[1], _StorageType) and pid[3] == "cpu"):
            raise Unsupported(f"persistent id {pid!r}")
        _, dtype, key, _, numel = pid
        if key not in self.storages:
            data = self.archive.read(f"{self.root}data/{key}")
            array = np.frombuffer(data, dtype=np.dtype(dtype).newbyteorder("<" if self.byte_order == "<" else ">"))
            if array.size != numel:
                raise Unsupported(f"storage {key}: {array.size} elements, the pickle says {numel}")
            self.storages[key] = array.astype(np.dtype(dtype), copy=False)  # native byte order
        return self.storages[key]


def _rebuild_tensor(storage, offset, size, stride, requires_grad=False, hooks=None, metadata=None):
    """torch._utils._rebuild_tensor_v2's view of a storage, as a numpy copy (a tensor without hooks)."""
    if not isinstance(storage, np.ndarray) or hooks or metadata:
        raise Unsupported("a tensor with hooks or metadata")
    size, stride = tuple(size), tuple(stride)
    if any(n < 0 for n in size) or any(s < 0 for s in stride) or len(size) != len(stride):
        raise Unsupported(f"tensor size {size}, stride {stride}")
    last = offset + sum((n - 1) * s for n, s in zip(size, stride, strict=True)) if all(size) else offset - 1
    if offset < 0 or last >= storage.size:
        raise Unsupported(f"tensor outside its storage (offset {offset}, size {size}, stride {stride})")
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=size,
                                           strides=[s * storage.itemsize for s in stride])
    return np.array(view, copy=True, order="C")

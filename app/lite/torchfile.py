"""Read a state dict that ``torch.save`` wrote, into NumPy arrays, without torch.

The file is a zip archive: ``<name>/data.pkl`` pickles the dict, and every
tensor's storage is a raw little-endian file ``<name>/data/<key>``. The
unpickler here resolves only the few globals a plain state dict uses (storage
types, ``_rebuild_tensor_v2``, ``OrderedDict``), like ``weights_only=True``,
and refuses anything else.

>>> import io, zipfile
>>> buf = io.BytesIO()
>>> with zipfile.ZipFile(buf, "w") as z:
...     z.writestr("w/data.pkl", b"\\x80\\x02}q\\x00.")
>>> read_state_dict(buf.getvalue())
{}
"""

from __future__ import annotations

import io
import pickle
import zipfile
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["TorchFileError", "read_state_dict"]

STORAGE_DTYPES = {
    "HalfStorage": np.float16,
    "FloatStorage": np.float32,
    "DoubleStorage": np.float64,
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}


class TorchFileError(ValueError):
    """The bytes are not a state dict of plain tensors that ``torch.save`` wrote."""


class _StorageType:
    def __init__(self, name: str):
        self.dtype = np.dtype(STORAGE_DTYPES[name])


def _rebuild_tensor(storage: np.ndarray, offset: int, size: Sequence[int],
                    stride: Sequence[int], *_: Any) -> np.ndarray:
    if not size:
        return np.array(storage[offset])
    if len(storage) < offset + 1 + sum((n - 1) * s for n, s in zip(size, stride, strict=True)):
        raise TorchFileError("a tensor reaches past the end of its storage")
    item = storage.dtype.itemsize
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=tuple(size),
                                           strides=tuple(s * item for s in stride))
    return np.array(view)  # a copy: contiguous and writable


class _Unpickler(pickle.Unpickler):
    def __init__(self, data: bytes, archive: zipfile.ZipFile, prefix: str):
        super().__init__(io.BytesIO(data))
        self.archive = archive
        self.prefix = prefix
        self.storages: dict[str, np.ndarray] = {}

    def find_class(self, module: str, name: str) -> Any:
        if module == "torch" and name in STORAGE_DTYPES:
            return _StorageType(name)
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if (module, name) == ("collections", "OrderedDict"):
            return OrderedDict
        raise TorchFileError(f"unexpected object {module}.{name} in a state dict")

    def persistent_load(self, pid: Any) -> np.ndarray:
        if not (isinstance(pid, tuple) and len(pid) >= 5 and pid[0] == "storage"
                and isinstance(pid[1], _StorageType)):
            raise TorchFileError(f"unexpected persistent id {str(pid)[:60]}")
        kind, key, numel = pid[1], str(pid[2]), int(pid[4])
        if key not in self.storages:
            try:
                raw = self.archive.read(f"{self.prefix}/data/{key}")
            except KeyError as err:
                raise TorchFileError(f"storage {key} is missing from the archive") from err
            arr = np.frombuffer(raw, dtype=kind.dtype.newbyteorder("<"))
            if len(arr) < numel:
                raise TorchFileError(f"storage {key} holds {len(arr)} values, not {numel}")
            self.storages[key] = arr.astype(kind.dtype, copy=False)
        return self.storages[key]


def read_state_dict(data: bytes) -> dict[str, np.ndarray]:
    """The tensors of a ``torch.save``-d state dict, by name, as NumPy arrays."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        pickles = [n for n in archive.namelist() if n.endswith("/data.pkl")]
        if len(pickles) != 1:
            raise TorchFileError("expected one data.pkl in the archive")
        prefix = pickles[0][: -len("/data.pkl")]
        order = f"{prefix}/byteorder"
        if order in archive.namelist() and archive.read(order).strip() != b"little":
            raise TorchFileError("only little-endian tensor files are supported")
        state = _Unpickler(archive.read(pickles[0]), archive, prefix).load()
    except (zipfile.BadZipFile, pickle.UnpicklingError, EOFError) as err:
        raise TorchFileError(f"not a torch state-dict file: {err}") from err
    if not isinstance(state, dict) or not all(
            isinstance(k, str) and isinstance(v, np.ndarray) for k, v in state.items()):
        raise TorchFileError("the file does not hold a dict of tensors")
    return dict(state)

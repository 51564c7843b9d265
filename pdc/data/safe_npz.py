"""Reading ``.npz`` files that hold pickled objects (GRAB) without letting them run code.

A pickle names the callables that rebuild its objects, so loading an untrusted one with
``np.load(allow_pickle=True)`` can run anything. Here each ``.npy`` member is parsed by hand: plain
arrays go through NumPy with pickles disallowed, and object arrays through an unpickler that
admits only what NumPy arrays and dtypes need. Dicts, lists, tuples, strings and numbers are
pickle opcodes and need no callables; everything else is refused with ``UnsafePickleError``.
"""

from __future__ import annotations

import importlib
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

_ALLOWED = {
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
    ("numpy", "ndarray"), ("numpy", "dtype"),
}


class UnsafePickleError(pickle.UnpicklingError):
    """A pickle asked for something other than NumPy arrays and plain Python data."""


class _RestrictedUnpickler(pickle.Unpickler):
    def __init__(self, fp, where: str):
        super().__init__(fp)
        self.where = where

    def find_class(self, module: str, name: str):
        if (module, name) in _ALLOWED:
            if module.startswith("numpy.core"):  # files written by NumPy 1.x
                module = "numpy._core" + module[len("numpy.core"):]
            return getattr(importlib.import_module(module), name)
        raise UnsafePickleError(f"{self.where}: refusing to unpickle {module}.{name}: only NumPy "
                                "arrays, dicts, lists, strings and numbers are allowed")

    def persistent_load(self, pid):
        raise UnsafePickleError(f"{self.where}: refusing a persistent id in the pickle")


def _read_member(fp, where: str) -> Any:
    version = np.lib.format.read_magic(fp)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp)
    elif version in ((2, 0), (3, 0)):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp)
    else:
        raise ValueError(f"{where}: unsupported .npy version {version}")
    if not dtype.hasobject:
        count = int(np.prod(shape))
        data = np.frombuffer(fp.read(count * dtype.itemsize), dtype=dtype, count=count).copy()
        if fortran:
            return data.reshape(shape[::-1]).transpose()
        return data.reshape(shape)
    array = _RestrictedUnpickler(fp, where).load()
    if not isinstance(array, np.ndarray):
        raise ValueError(f"{where}: object member is not an array")
    return array


def load_npz(path: str | Path, keys: list[str] | None = None) -> dict[str, Any]:
    """Members of an npz as a dict of arrays; 0-d object arrays are unwrapped (``.item()``).

    Raises ``ValueError`` naming the file for a corrupt or truncated archive, and
    ``UnsafePickleError`` for a pickle that asks for anything beyond plain data.
    """
    path = Path(path)
    out: dict[str, Any] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            for member in zf.namelist():
                key = member[:-4] if member.endswith(".npy") else member
                if keys is not None and key not in keys:
                    continue
                with zf.open(member) as fp:
                    value = _read_member(fp, f"{path}:{key}")
                if value.dtype.hasobject and value.shape == ():
                    value = value.item()
                out[key] = value
    except UnsafePickleError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, pickle.UnpicklingError, ValueError) as exc:
        raise ValueError(f"{path}: cannot read ({exc})") from exc
    return out

"""Writing ``.npz`` files deterministically and atomically.

``np.savez`` stamps each member with the current time, so the same arrays give different bytes
(and DVC hashes) on every run; here members get a fixed timestamp. Files are written to a
temporary name and renamed, so an interrupted write never leaves a half file behind.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

_EPOCH = (1980, 1, 1, 0, 0, 0)


def save_npz(path: str | Path, compress: bool = True, allow_pickle: bool = False,
             **arrays) -> Path:
    """Write ``arrays`` to ``path`` as an npz readable by ``np.load``.

    ``allow_pickle`` lets object arrays through (needed only to write GRAB's pickled dicts).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    try:
        with zipfile.ZipFile(tmp, "w", compression=method) as zf:
            for key, value in arrays.items():
                info = zipfile.ZipInfo(f"{key}.npy", date_time=_EPOCH)
                info.compress_type = method
                info.external_attr = 0o644 << 16
                with zf.open(info, "w", force_zip64=True) as fp:  # streamed, no copy
                    np.lib.format.write_array(fp, np.asanyarray(value),
                                              allow_pickle=allow_pickle)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def load_arrays(path: str | Path, keys: list[str]) -> dict[str, np.ndarray]:
    """Plain (non-object) arrays ``keys`` of an npz, where present; pickles are never loaded.

    Members stored uncompressed (as AMASS's are) are read straight from their offset in the
    file, skipping zipfile's buffered copy; compressed ones go through ``np.load``.
    """
    path = Path(path)
    out: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as zf, open(path, "rb") as raw:
        names = set(zf.namelist())
        for key in keys:
            info = zf.getinfo(f"{key}.npy") if f"{key}.npy" in names else None
            if info is None:
                continue
            if info.compress_type != zipfile.ZIP_STORED or info.flag_bits & 0x1:
                with zf.open(info) as fp:
                    out[key] = np.lib.format.read_array(fp, allow_pickle=False)
                continue
            raw.seek(info.header_offset)
            local = raw.read(30)
            if local[:4] != b"PK\x03\x04":
                raise zipfile.BadZipFile(f"{path}: bad local header for {key}")
            name_len = int.from_bytes(local[26:28], "little")
            extra_len = int.from_bytes(local[28:30], "little")
            raw.seek(info.header_offset + 30 + name_len + extra_len)
            out[key] = np.lib.format.read_array(raw, allow_pickle=False)
    return out

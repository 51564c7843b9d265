"""Skeleton offsets from a user's own SMPL-X model file (``SMPLX_NEUTRAL.npz``).

The file is licensed and never shipped: users pass its path. Only three arrays are read, without
``allow_pickle``: ``v_template`` [V, 3], ``J_regressor`` [55, V] and ``kintree_table`` [2, 55].
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from pdc.humanoid import skeleton as sk


def skeleton_from_smplx(path: str | Path) -> "sk.Skeleton":
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as f:
            missing = [k for k in ("v_template", "J_regressor", "kintree_table") if k not in f]
            if missing:
                raise ValueError(f"{path}: not an SMPL-X model file, missing {', '.join(missing)}")
            v_template = np.asarray(f["v_template"], dtype=np.float64)
            regressor = np.asarray(f["J_regressor"], dtype=np.float64)
            kintree = np.asarray(f["kintree_table"]).astype(np.int64)
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path}: cannot read SMPL-X model file ({exc})") from exc
    if v_template.ndim != 2 or v_template.shape[1] != 3:
        raise ValueError(f"{path}: v_template has shape {v_template.shape}, expected [V, 3]")
    if regressor.shape != (55, v_template.shape[0]):
        raise ValueError(f"{path}: J_regressor has shape {regressor.shape}, "
                         f"expected (55, {v_template.shape[0]}) for an SMPL-X model")
    if kintree.shape != (2, 55):
        raise ValueError(f"{path}: kintree_table has shape {kintree.shape}, expected (2, 55)")
    joints_s = regressor @ v_template  # [55, 3] SMPL axes
    parent_of = {int(c): int(p) for p, c in zip(kintree[0], kintree[1])}
    idx = sk.SMPLX_JOINT_INDEX
    offsets = np.zeros((sk.NUM_BODIES, 3))
    for i in range(1, sk.NUM_BODIES):
        j, pj = int(idx[i]), int(idx[sk.PARENTS[i]])
        if parent_of.get(j) != pj:
            raise ValueError(f"{path}: kintree_table gives joint {j} ({sk.BODY_NAMES[i]}) the "
                             f"parent {parent_of.get(j)}, expected {pj}: not an SMPL-X tree")
        offsets[i] = sk.SMPL_TO_HUMANOID @ (joints_s[j] - joints_s[pj])
    return sk.Skeleton(offsets_h=offsets, pelvis_rest_s=joints_s[0].copy())

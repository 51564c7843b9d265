"""MJCF object assets: writing one per object, and putting them into scenes.

An object folder (``data/processed/objects/<name>/``) holds ``object.xml``, ``visual.obj``,
``hull_000.obj``... and ``info.json``. The MJCF has one body ``object`` with a free joint
``root``, the visual mesh as geom ``visual`` (group 2, no collisions, no mass) and each convex
hull as geom ``hull_NNN`` (group 3, the collision geometry); the body's inertia is explicit
(from the mesh and the density, see ``build.py``). Names are unprefixed: ``add_object`` prefixes
them per instance (``<prefix>object``, ``<prefix>root``, ...), so a scene can hold several.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from pdc.data import rotations as rot

XML_NAME = "object.xml"
INFO_NAME = "info.json"
VISUAL_GROUP = 2
COLLISION_GROUP = 3
OBJECT_RGBA = (0.85, 0.55, 0.25, 1.0)


def _fmt(values) -> str:
    """Numbers for an MJCF attribute; round-off below 1e-12 written as 0."""
    return " ".join(f"{0.0 if abs(v) < 1e-12 else float(v):.9g}" for v in np.ravel(values))


def write_object_xml(folder: Path, name: str, hull_files: list[str], mass: float,
                     com: np.ndarray, inertia: np.ndarray, friction: tuple[float, ...],
                     condim: int, visual_file: str = "visual.obj") -> Path:
    """``folder/object.xml`` for one object; ``inertia`` [3, 3] about ``com`` (object frame)."""
    root = ET.Element("mujoco", model=name)
    ET.SubElement(root, "compiler", angle="radian", meshdir=".")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "mesh", name="visual", file=visual_file, inertia="shell")
    for i, f in enumerate(hull_files):
        ET.SubElement(asset, "mesh", name=f"hull_{i:03d}", file=f, inertia="convex")
    world = ET.SubElement(root, "worldbody")
    body = ET.SubElement(world, "body", name="object")
    ET.SubElement(body, "freejoint", name="root")
    ixx, iyy, izz = np.diag(inertia)
    ET.SubElement(body, "inertial", pos=_fmt(com), mass=f"{mass:.9g}",
                  fullinertia=_fmt([ixx, iyy, izz, inertia[0, 1], inertia[0, 2], inertia[1, 2]]))
    ET.SubElement(body, "geom", name="visual", type="mesh", mesh="visual", contype="0",
                  conaffinity="0", group=str(VISUAL_GROUP), mass="0", rgba=_fmt(OBJECT_RGBA))
    for i in range(len(hull_files)):
        ET.SubElement(body, "geom", name=f"hull_{i:03d}", type="mesh", mesh=f"hull_{i:03d}",
                      group=str(COLLISION_GROUP), mass="0", friction=_fmt(friction),
                      condim=str(condim), rgba="0.3 0.6 0.9 0.5")
    ET.indent(root)
    path = folder / XML_NAME
    path.write_text(ET.tostring(root, encoding="unicode") + "\n")
    return path


@dataclass(frozen=True)
class ObjectAsset:
    """A built object: its folder and ``info.json`` (docs/artifacts.md)."""

    name: str
    folder: Path
    info: dict
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def xml(self) -> Path:
        return self.folder / XML_NAME

    @staticmethod
    def load(folder: str | Path) -> "ObjectAsset":
        folder = Path(folder)
        info = json.loads((folder / INFO_NAME).read_text())
        return ObjectAsset(info["name"], folder, info)

    def hull_points(self) -> np.ndarray:
        """[N, 3] vertices of all collision hulls (object frame), read from disk once per
        asset (read-only: a task's resets ask for it every episode)."""
        if "hull_points" not in self._cache:
            import trimesh
            pts = np.concatenate([trimesh.load(self.folder / f, force="mesh").vertices
                                  for f in self.info["hull_files"]])
            pts.flags.writeable = False
            self._cache["hull_points"] = pts
        return self._cache["hull_points"]

    def rest_height(self, quat: np.ndarray = (1.0, 0.0, 0.0, 0.0)) -> float:
        """Height of the object's origin above a flat support it rests on with orientation
        ``quat`` (w, x, y, z): minus the lowest collision point after rotating."""
        pts = rot.quat_rotate(np.asarray(quat, dtype=np.float64)[None], self.hull_points())
        return float(-pts[:, 2].min())


def add_object(spec: mujoco.MjSpec, asset: ObjectAsset | str | Path,
               pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0), prefix: str | None = None,
               free: bool = True, parent=None):
    """Attach an object asset to ``spec`` at ``pos`` / ``quat`` (w, x, y, z) in ``parent``'s
    frame (default: the world body); returns the attached body ``<prefix>object``.

    ``prefix`` (default ``'<name>/'``) names this instance's elements: body
    ``<prefix>object``, free joint ``<prefix>root``, geoms ``<prefix>visual`` and
    ``<prefix>hull_NNN``. ``free=False`` removes the free joint (a fixed object). Mesh files
    are read from the object folder when the scene compiles."""
    if not isinstance(asset, ObjectAsset):
        asset = ObjectAsset.load(asset)
    prefix = f"{asset.name}/" if prefix is None else prefix
    child = mujoco.MjSpec.from_file(str(asset.xml))
    frame = (parent or spec.worldbody).add_frame(pos=list(map(float, pos)),
                                                 quat=list(map(float, quat)))
    spec.attach(child, prefix=prefix, frame=frame)
    if not free:
        spec.delete(spec.joint(f"{prefix}root"))
    return spec.body(f"{prefix}object")

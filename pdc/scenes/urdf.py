"""A small reader for scene_synthesizer's URDF export: links, joints and geometry, with every
link's world pose at the zero configuration (the tree is walked from the root link)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh.transformations as tf


@dataclass
class UrdfGeom:
    name: str
    kind: str                 # "box" | "mesh" | "cylinder" | "sphere"
    T_l: np.ndarray           # [4, 4] pose in the link frame
    size: np.ndarray          # box: full extents; cylinder: (radius, length); sphere: (radius,)
    mesh: str = ""            # mesh file (absolute path)
    rgba: tuple = (0.7, 0.7, 0.7, 1.0)


@dataclass
class UrdfJoint:
    name: str
    kind: str                 # "fixed" | "revolute" | "continuous" | "prismatic"
    parent: str
    child: str
    T_p: np.ndarray           # [4, 4] child frame in the parent frame
    axis: np.ndarray          # [3] in the child frame
    limit: tuple[float, float] = (0.0, 0.0)


@dataclass
class UrdfModel:
    links: dict[str, dict[str, list[UrdfGeom]]]   # link -> {"visual": [...], "collision": [...]}
    joints: list[UrdfJoint]
    T_w: dict[str, np.ndarray] = field(default_factory=dict)  # link -> [4, 4] world pose

    def parent_joint(self, link: str) -> UrdfJoint | None:
        return next((j for j in self.joints if j.child == link), None)


def _origin(el) -> np.ndarray:
    o = el.find("origin") if el is not None else None
    xyz = [0.0, 0.0, 0.0] if o is None else [float(v) for v in o.get("xyz", "0 0 0").split()]
    rpy = [0.0, 0.0, 0.0] if o is None else [float(v) for v in o.get("rpy", "0 0 0").split()]
    T = tf.euler_matrix(*rpy, axes="sxyz")
    T[:3, 3] = xyz
    return T


def _geom(el, root: Path) -> UrdfGeom | None:
    g = el.find("geometry")
    if g is None or len(g) == 0:
        return None
    shape = g[0]
    name = el.get("name", "")
    rgba = (0.7, 0.7, 0.7, 1.0)
    mat = el.find("material/color")
    if mat is not None:
        rgba = tuple(float(v) for v in mat.get("rgba").split())
    if shape.tag == "box":
        return UrdfGeom(name, "box", _origin(el), np.array(shape.get("size").split(), float),
                        rgba=rgba)
    if shape.tag == "mesh":
        scale = np.array(shape.get("scale", "1 1 1").split(), float)
        return UrdfGeom(name, "mesh", _origin(el), scale, str(root / shape.get("filename")),
                        rgba=rgba)
    if shape.tag == "cylinder":
        return UrdfGeom(name, "cylinder", _origin(el),
                        np.array([float(shape.get("radius")), float(shape.get("length"))]),
                        rgba=rgba)
    if shape.tag == "sphere":
        return UrdfGeom(name, "sphere", _origin(el), np.array([float(shape.get("radius"))]),
                        rgba=rgba)
    return None


def read_urdf(path: str | Path) -> UrdfModel:
    path = Path(path)
    root = ET.parse(path).getroot()
    links = {}
    for link in root.findall("link"):
        geoms = {"visual": [], "collision": []}
        for kind in geoms:
            for el in link.findall(kind):
                g = _geom(el, path.parent)
                if g is not None:
                    geoms[kind].append(g)
        links[link.get("name")] = geoms
    joints = []
    for j in root.findall("joint"):
        axis = j.find("axis")
        lim = j.find("limit")
        joints.append(UrdfJoint(
            j.get("name"), j.get("type"), j.find("parent").get("link"),
            j.find("child").get("link"), _origin(j),
            np.array((axis.get("xyz") if axis is not None else "1 0 0").split(), float),
            (float(lim.get("lower", 0)), float(lim.get("upper", 0))) if lim is not None
            else (0.0, 0.0)))
    model = UrdfModel(links, joints)
    children = {j.child for j in joints}
    stack = [(name, np.eye(4)) for name in links if name not in children]
    while stack:
        name, T = stack.pop()
        model.T_w[name] = T
        stack += [(j.child, T @ j.T_p) for j in joints if j.parent == name]
    return model

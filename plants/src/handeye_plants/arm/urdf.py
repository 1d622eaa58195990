"""An arm from its URDF, parsed with yourdfpy (extra ``urdf``).

The URDF is read for its kinematics only (no meshes are loaded): the serial path of
joints from the root link to a ``tip`` link becomes a :class:`~.chain.Chain`, each joint
its ``origin`` and its motion about (or along) its ``axis``; fixed joints are steps without
a variable; continuous joints are revolute without a range. A path with a floating or
planar joint, or a mimic joint, is refused.

A file is named by a path, or ROS-style as ``package://NAME/REST``: ``NAME`` is looked up
as a directory under ``share/`` of the environment's prefixes (including the one of
cmeel-packaged wheels such as example-robot-data) and of ``AMENT_PREFIX_PATH``, or in
``ROS_PACKAGE_PATH``.
"""

from __future__ import annotations

import math
import os
import site
import sys
from pathlib import Path
from typing import Any

import numpy as np

from handeye_hal.errors import ConfigError
from handeye_plants.arm.chain import Chain, Kind, Step

__all__ = ["load_urdf", "resolve_package"]


def _package_roots() -> list[Path]:
    """Directories a ``package://NAME`` may be found in (NAME below one of them)."""
    prefixes = [Path(sys.prefix)] + [Path(p) for p in site.getsitepackages()]
    roots = []
    for prefix in prefixes:
        roots += [prefix / "share", prefix / "cmeel.prefix" / "share"]
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry:
            roots.append(Path(entry) / "share")
    roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return roots


def resolve_package(name: str) -> Path:
    """The file a path or a ``package://NAME/REST`` URL names (unchecked for a path).

    Raises
    ------
    ConfigError
        No directory ``NAME`` in any of the searched roots.
    """
    if not name.startswith("package://"):
        return Path(name).expanduser()
    package, _, rest = name[len("package://"):].partition("/")
    roots = _package_roots()
    for root in roots:
        if (root / package).is_dir():
            return root / package / rest
    raise ConfigError(f"{name}: no package {package!r} found under "
                      f"{', '.join(str(r) for r in roots if r.is_dir()) or 'any share/'}; "
                      "install the package that ships it (for example-robot-data: pip "
                      "install example-robot-data) or give the URDF's path")


def load_urdf(name: str, tip: str = "") -> Chain:
    """The chain of the URDF ``name`` (a path or ``package://`` URL) from its root link to
    ``tip`` (default: the end of the longest path of joints).

    Raises
    ------
    ConfigError
        The file is missing or not a URDF, the tip is no link of it, or the path holds a
        joint the plant cannot move (floating, planar, mimic).
    """
    try:
        import yourdfpy
    except ImportError as exc:
        raise ConfigError("reading a URDF needs yourdfpy: pip install "
                          "'handeye-plants[urdf]'") from exc
    path = resolve_package(name)
    if not path.is_file():
        raise ConfigError(f"URDF {name!r}: no such file ({path})")
    try:
        urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False,
                                  build_collision_scene_graph=False,
                                  load_collision_meshes=False)
    except Exception as exc:  # lxml and yourdfpy raise many kinds on a bad file
        raise ConfigError(f"URDF {name!r} cannot be read: {exc}") from exc
    joints = {j.child: j for j in urdf.robot.joints}  # a tree: one parent joint per link
    links = [link.name for link in urdf.robot.links]
    if not tip:
        tip = max(links, key=lambda link: _depth(link, joints))
    if tip not in links:
        raise ConfigError(f"URDF {name!r} has no link {tip!r} (links: {', '.join(links)})")
    path_joints = []
    link = tip
    while link in joints:
        path_joints.append(joints[link])
        link = joints[link].parent
    steps = [_step(joint, name) for joint in reversed(path_joints)]
    if not any(step.kind != "fixed" for step in steps):
        raise ConfigError(f"URDF {name!r}: no movable joint between its root {link!r} and "
                          f"the tip {tip!r}; name the arm's last link as tip")
    return Chain(str(urdf.robot.name or path.stem), link, tuple(steps))


def _depth(link: str, joints: dict[str, Any]) -> int:
    depth = 0
    while link in joints:
        link, depth = joints[link].parent, depth + 1
    return depth


def _step(joint: Any, where: str) -> Step:
    origin = np.eye(4) if joint.origin is None else np.array(joint.origin, dtype=float)
    if joint.type in ("floating", "planar"):
        raise ConfigError(f"URDF {where!r}: joint {joint.name!r} is {joint.type}; an arm "
                          "plant moves revolute, continuous and prismatic joints only")
    if joint.mimic is not None:
        raise ConfigError(f"URDF {where!r}: joint {joint.name!r} mimics {joint.mimic.joint!r}"
                          "; choose a tip whose path has no mimic joint")
    kinds: dict[str, Kind] = {"revolute": "revolute", "continuous": "revolute",
                              "prismatic": "prismatic", "fixed": "fixed"}
    kind = kinds[joint.type]
    axis = np.array([1.0, 0.0, 0.0] if joint.axis is None else joint.axis, dtype=float)
    if kind != "fixed":
        norm = float(np.linalg.norm(axis))
        if not norm > 0:
            raise ConfigError(f"URDF {where!r}: joint {joint.name!r} has a zero axis")
        axis = axis / norm
    lower, upper = -math.inf, math.inf
    limit = joint.limit if joint.type in ("revolute", "prismatic") else None
    if limit is not None and limit.lower is not None and limit.upper is not None:
        lower, upper = float(limit.lower), float(limit.upper)
    return Step(joint.name, kind, joint.child, origin, axis, np.eye(4), lower, upper)

"""The visual and collision geometry of a Robot, as Pinocchio GeometryModels.

Kept apart from :mod:`.robot` because only viewers need it: it resolves
mesh URIs against the robot's package folders and removes locked joints as
the dynamics model does.

Pinocchio 4.1 does not skip a mesh it cannot find: ``buildGeomFromUrdf``
raises ``ValueError: Mesh <filename> could not be found.`` at the first one
(``Could not load resource <path>`` for an absolute path that does not
exist or a file its loader cannot read), and builds nothing. So the mesh
URIs are resolved here first, by Pinocchio's rules (``package://`` and
``model://`` against each package folder in turn, then ``ROS_PACKAGE_PATH``
and ``AMENT_PREFIX_PATH``; ``file://`` and absolute paths as they are;
relative paths against the package folders). :func:`robot_geometry` puts a
placeholder in the place of each mesh that cannot be loaded, lets
Pinocchio build the rest, and gives each placeholder a simple shape
spanning its link (:func:`_stand_in`), keeping every mesh that was found.
:func:`geometry_models` refuses such a robot instead, naming the mesh.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from ..errors import InputError
from .meshes import mesh_file, mesh_search_dirs
from .urdf import build_model, build_reduced, native_output_captured
from .urdf_checks import read_urdf, urdf_text

__all__ = ["RobotGeometry", "geometry_models", "robot_geometry"]

_KINDS = {"visual": pin.GeometryType.VISUAL, "collision": pin.GeometryType.COLLISION}
# What stands in for a missing mesh while Pinocchio builds the models (replaced after).
_PLACEHOLDER = '<sphere radius="0.001"/>'


@dataclass(frozen=True)
class RobotGeometry:
    """A robot's geometry, with the meshes that could not be loaded drawn as simple shapes.

    Attributes
    ----------
    visual, collision : pinocchio.GeometryModel
        The models, locked joints removed as in ``robot.model``.
    missing : tuple of str
        The mesh files (as the URDF names them) that could not be found or
        read, each once, in file order; their geometry objects are simple
        shapes (a capsule to the link's child joint, a box around several
        children, a sphere at a leaf link).
    replaced : int
        How many geometry objects (visual and collision) are such shapes.
    """

    visual: pin.GeometryModel
    collision: pin.GeometryModel
    missing: tuple[str, ...] = ()
    replaced: int = 0


@dataclass
class _MeshRef:
    """One ``<mesh>`` of a link's ``<visual>`` or ``<collision>``: its element and object name."""

    element: ET.Element
    parent: ET.Element  # its <geometry>
    filename: str
    kind: str  # "visual" or "collision"
    name: str  # Pinocchio's geometry object name: <link>_<index among the link's kind>


def _mesh_refs(root: ET.Element) -> list[_MeshRef]:
    """Every mesh of the URDF's links, in file order."""
    refs = []
    for link in root.findall("link"):
        for kind in _KINDS:
            for k, item in enumerate(link.findall(kind)):
                geometry = item.find("geometry")
                mesh = None if geometry is None else geometry.find("mesh")
                if mesh is not None:
                    name = f"{link.get('name')}_{k}"
                    refs.append(_MeshRef(mesh, geometry, mesh.get("filename", ""), kind, name))
    return refs


# ---------------------------------------------------------------------------
# Building the models
# ---------------------------------------------------------------------------


def _build(full: pin.Model, robot, xml: str | None):
    """(visual, collision) from the file (``xml`` None) or from ``xml``; each mesh loaded once."""
    loader = coal.CachedMeshLoader()
    out = []
    # urdfdom and the mesh loader print on the C-level streams: keep them quiet.
    with native_output_captured():
        for kind in _KINDS.values():
            if xml is None:
                out.append(
                    pin.buildGeomFromUrdf(
                        full,
                        str(robot.urdf_path),
                        kind,
                        package_dirs=robot.package_dirs,
                        mesh_loader=loader,
                    )
                )
            else:
                out.append(
                    pin.buildGeomFromUrdfString(
                        full, xml, kind, package_dirs=robot.package_dirs, mesh_loader=loader
                    )
                )
    return out


def _failed_mesh(error: Exception, refs: list[_MeshRef], dirs, skip: set[str]) -> str | None:
    """The file name of the mesh a Pinocchio error is about, if it names one not yet skipped."""
    text = str(error)
    found = re.search(r"Mesh (.+?) could not be found", text)
    if found and found.group(1) not in skip:
        return found.group(1)
    named = {os.path.normpath(p) for p in re.findall(r"resource (\S+)", text)}
    for ref in refs:
        path = mesh_file(ref.filename, dirs)
        if ref.filename not in skip and path and os.path.normpath(path) in named:
            return ref.filename
    return None


def _with_placeholders(root: ET.Element, refs: list[_MeshRef], missing: set[str]) -> str:
    """The URDF text with each mesh in ``missing`` replaced by a placeholder sphere."""
    placeholder = ET.fromstring(_PLACEHOLDER)
    for ref in refs:
        if ref.filename in missing:
            index = list(ref.parent).index(ref.element)
            ref.parent.remove(ref.element)
            ref.element = ET.Element(placeholder.tag, placeholder.attrib)
            ref.parent.insert(index, ref.element)
    return urdf_text(root)


def _root(robot) -> ET.Element:
    if robot.urdf_xml is not None:
        return ET.fromstring(robot.urdf_xml)
    root, _ = read_urdf(Path(robot.urdf_path))
    return root


def robot_geometry(robot, *, missing: str = "shapes") -> RobotGeometry:
    """The visual and collision geometry of ``robot`` (a Robot), missing meshes drawn as shapes.

    Mesh URIs (``package://``) are resolved against ``robot.package_dirs``.
    A repaired robot's geometry is read from its repaired URDF text
    (``robot.urdf_xml``). Locked joints are removed as in ``robot.model``.

    Parameters
    ----------
    missing : {"shapes", "raise"}
        What to do with a mesh that cannot be found (or read): draw its
        geometry object as a simple shape spanning its link
        (:attr:`RobotGeometry.missing` names the files), or raise.

    Raises
    ------
    InputError
        With ``missing="raise"``, naming the first mesh that cannot be found;
        or if Pinocchio cannot load the geometry for another reason.
    """
    if missing not in ("shapes", "raise"):
        raise InputError(f"missing={missing!r}: expected 'shapes' or 'raise'")
    full = build_model(robot.urdf_path, xml=robot.urdf_xml)
    root = _root(robot)
    refs = _mesh_refs(root)
    dirs = mesh_search_dirs(robot.package_dirs)
    lost = {r.filename for r in refs if mesh_file(r.filename, dirs) is None}
    xml = robot.urdf_xml
    while True:
        if lost and missing == "raise":
            _refuse(robot, refs, lost)
        if lost:
            xml = _with_placeholders(root, refs, lost)
        try:
            visual, collision = _build(full, robot, xml)
            break
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError/std::exception
            name = _failed_mesh(exc, refs, dirs, lost)
            if name is None:
                text = " ".join(str(exc).split())
                raise InputError(
                    f"robot '{robot.name}': cannot load its geometry ({text})"
                ) from None
            lost.add(name)
    replaced = 0
    if lost:
        radius = _stand_in_radius(full)
        children = _child_offsets(root)
        for ref in refs:
            model = visual if ref.kind == "visual" else collision
            if ref.filename in lost and model.existGeometryName(ref.name):
                obj = model.geometryObjects[model.getGeometryId(ref.name)]
                link = full.frames[obj.parentFrame]
                _stand_in(obj, link, children.get(link.name, []), radius)
                replaced += 1
    if robot.locked_joints:
        _, (visual, collision) = build_reduced(full, robot.locked_joints, [visual, collision])
    order = [r.filename for r in refs if r.filename in lost]
    return RobotGeometry(visual, collision, tuple(dict.fromkeys(order)), replaced)


def _refuse(robot, refs: list[_MeshRef], lost: set[str]) -> None:
    first = next(r.filename for r in refs if r.filename in lost)
    raise InputError(
        f"robot '{robot.name}': {len(lost)} mesh file(s) not found or unreadable, the first "
        f"'{first}' (searched {len(robot.package_dirs)} package folder(s)): give the "
        "folder the package:// URIs resolve against with --package-dir DIR"
    )


def geometry_models(robot):
    """(visual_model, collision_model) of ``robot`` (a Robot) as Pinocchio GeometryModels.

    Mesh URIs (``package://``) are resolved against ``robot.package_dirs``.
    A repaired robot's geometry is read from its repaired URDF text
    (``robot.urdf_xml``). Locked joints are removed as in ``robot.model``.
    A mesh that cannot be found is an :class:`~fsmc_pin.errors.InputError`
    naming it; :func:`robot_geometry` draws it as a simple shape instead.
    """
    geometry = robot_geometry(robot, missing="raise")
    return geometry.visual, geometry.collision


# ---------------------------------------------------------------------------
# Simple shapes for the meshes that could not be loaded
# ---------------------------------------------------------------------------


def _child_offsets(root: ET.Element) -> dict[str, list[np.ndarray]]:
    """Link name -> the origins [m] of its child joints, in the link's frame."""
    out: dict[str, list[np.ndarray]] = {}
    for joint in root.findall("joint"):
        parent = joint.find("parent")
        origin = joint.find("origin")
        if parent is None:
            continue
        xyz = np.zeros(3)
        if origin is not None and origin.get("xyz"):
            try:
                xyz = np.array([float(x) for x in origin.get("xyz").split()][:3])
            except ValueError:  # validated at loading; never here
                continue
        out.setdefault(parent.get("link", ""), []).append(xyz)
    return out


def _stand_in_radius(model: pin.Model) -> float:
    """2.5 % of the arm's reach (the joint offsets summed), within 0.01 .. 0.06 m."""
    reach = sum(
        float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)
    )
    return float(np.clip(0.025 * max(reach, 1e-3), 0.01, 0.06))


def _stand_in(obj: pin.GeometryObject, link: pin.Frame, offsets, radius: float) -> None:
    """Make ``obj`` (a placeholder on ``link``'s frame) a shape spanning the link.

    One child joint away from the link's origin: a capsule from the origin
    to it (radius at most a fifth of its length). Several: a box around the
    origin and all of them. None (a leaf link): a sphere at the origin.
    """
    offsets = [p for p in offsets if np.linalg.norm(p) > 1e-6]
    local = pin.SE3.Identity()
    if len(offsets) == 1:
        p = offsets[0]
        length = float(np.linalg.norm(p))
        r = min(radius, max(0.2 * length, 0.005))
        shape = coal.Capsule(r, length)
        axis = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), p / length)
        local = pin.SE3(axis.matrix(), 0.5 * p)
    elif offsets:
        pts = np.vstack([np.zeros(3), *offsets])
        lo, hi = pts.min(axis=0) - 0.5 * radius, pts.max(axis=0) + 0.5 * radius
        shape = coal.Box(*(hi - lo))
        local = pin.SE3(np.eye(3), 0.5 * (lo + hi))
    else:
        shape = coal.Sphere(1.5 * radius)
    obj.geometry = shape
    obj.placement = link.placement * local
    obj.meshScale = np.ones(3)
    obj.meshPath = ""

"""Mass properties of URDF geometry: boxes, cylinders, spheres, capsules and meshes.

Used by the repair ``inertia_from_geometry`` (:mod:`.repairs`) for links a
URDF gives no mass. Primitives use their closed forms; meshes are read with
trimesh (which yourdfpy already depends on), at the ``<mesh scale>`` of the
file, and a mesh that does not enclose a volume (open, or inside out) is
replaced by its convex hull, which is said. Every quantity is per unit
density: multiply the volume [m^3], the first moment and the inertia
[m^5] by the density [kg/m^3].
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .meshes import mesh_file, mesh_search_dirs

__all__ = ["Solid", "combine", "geometry_solids", "primitive_solid", "resolve_mesh"]


@dataclass
class Solid:
    """A homogeneous solid of unit density, in its link's frame.

    Attributes
    ----------
    volume : float
        [m^3], also its mass at 1 kg/m^3.
    center : ndarray, shape (3,)
        Centroid [m] in the link frame.
    inertia : ndarray, shape (3, 3)
        Inertia about the centroid, in link-frame axes, at 1 kg/m^3 [m^5].
    source : str
        What it was made from, for reports (``box``, ``mesh arm.stl (convex hull)``).
    """

    volume: float
    center: np.ndarray
    inertia: np.ndarray
    source: str


def primitive_solid(shape: ET.Element) -> Solid | None:
    """The unit-density solid of a ``<box>``, ``<cylinder>``, ``<sphere>`` or ``<capsule>``.

    In the shape's own frame (a cylinder's and capsule's axis is z, as in URDF);
    None for another tag.
    """
    tag = shape.tag
    if tag == "box":
        a, b, c = (float(x) for x in shape.get("size").split())
        v = a * b * c
        inertia = v / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    elif tag == "sphere":
        r = float(shape.get("radius"))
        v = 4.0 / 3.0 * math.pi * r**3
        inertia = 0.4 * v * r * r * np.eye(3)
    elif tag == "cylinder":
        r, h = float(shape.get("radius")), float(shape.get("length"))
        v = math.pi * r * r * h
        side = v * (3 * r * r + h * h) / 12.0
        inertia = np.diag([side, side, 0.5 * v * r * r])
    elif tag == "capsule":
        inertia, v = _capsule(float(shape.get("radius")), float(shape.get("length")))
    else:
        return None
    return Solid(v, np.zeros(3), inertia, tag)


def _capsule(r: float, h: float) -> tuple[np.ndarray, float]:
    """(inertia about the centroid, volume) of a cylinder of length h capped by hemispheres."""
    vc = math.pi * r * r * h
    vh = 2.0 / 3.0 * math.pi * r**3  # one hemisphere
    axial = 0.5 * vc * r * r + 2 * 0.4 * vh * r * r
    # A hemisphere about its own centroid (3r/8 from its flat face), moved to the centre.
    d = h / 2 + 3 * r / 8
    hemi_side = vh * (83.0 / 320.0) * r * r + vh * d * d
    side = vc * (3 * r * r + h * h) / 12.0 + 2 * hemi_side
    return np.diag([side, side, axial]), vc + 2 * vh


def resolve_mesh(uri: str, package_dirs) -> Path | None:
    """The file a mesh URI names, by Pinocchio's rules (:func:`.meshes.mesh_file`), or None."""
    found = mesh_file(uri, mesh_search_dirs(package_dirs))
    return None if found is None else Path(found)


def _mesh_solid(path: Path, scale) -> Solid:
    """The unit-density solid of a mesh file at ``scale``, with trimesh."""
    import trimesh  # deferred: only this repair reads meshes

    mesh = trimesh.load(str(path), force="mesh")
    if scale is not None:
        mesh.apply_transform(np.diag([*scale, 1.0]))
    source = f"mesh {path.name}"
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        mesh = mesh.convex_hull
        source += " (convex hull: the mesh encloses no volume)"
    props = mesh.mass_properties  # at density 1
    center = np.asarray(props["center_mass"], dtype=float)
    return Solid(float(props["mass"]), center, np.asarray(props["inertia"], dtype=float), source)


def _origin(el: ET.Element) -> tuple[np.ndarray, np.ndarray]:
    origin = el.find("origin")
    xyz = [0.0] * 3 if origin is None else [float(x) for x in origin.get("xyz", "0 0 0").split()]
    rpy = [0.0] * 3 if origin is None else [float(x) for x in origin.get("rpy", "0 0 0").split()]
    return np.array(xyz), pin.rpy.rpyToMatrix(*rpy)  # URDF's fixed-axis roll-pitch-yaw


def geometry_solids(link: ET.Element, package_dirs) -> tuple[list, list]:
    """(solids in the link frame, problems) of a link's collision geometry, else its visual.

    ``problems`` are one-clause strings (a mesh that cannot be found or read).
    """
    problems: list[str] = []
    for tag in ("collision", "visual"):
        solids = []
        for el in link.findall(tag):
            geom = el.find("geometry")
            shape = None if geom is None or len(geom) == 0 else geom[0]
            if shape is None:
                continue
            solid = _shape_solid(shape, package_dirs, problems)
            if solid is None:
                continue
            p, R = _origin(el)
            solids.append(
                Solid(solid.volume, R @ solid.center + p, R @ solid.inertia @ R.T, solid.source)
            )
        if solids:
            return solids, problems
    return [], problems


def _shape_solid(shape, package_dirs, problems) -> Solid | None:
    if shape.tag != "mesh":
        return primitive_solid(shape)
    uri = shape.get("filename", "")
    path = resolve_mesh(uri, package_dirs)
    if path is None:
        problems.append(f"mesh {uri!r} not found (add --package-dir)")
        return None
    scale = shape.get("scale")
    try:
        return _mesh_solid(path, None if scale is None else [float(x) for x in scale.split()])
    except Exception as exc:  # trimesh raises many kinds on a file it cannot read
        problems.append(f"mesh {path.name} cannot be read ({type(exc).__name__}: {exc})")
        return None


def combine(solids: list[Solid], density: float) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass [kg], centre of mass [m], inertia about it [kg m^2]) of the union at ``density``.

    The parts are taken as disjoint (overlaps count twice, as URDF geometry
    lists do not say otherwise).
    """
    mass = density * sum(s.volume for s in solids)
    com = sum(density * s.volume * s.center for s in solids) / mass
    inertia = np.zeros((3, 3))
    for s in solids:
        d = s.center - com
        m = density * s.volume
        inertia += density * s.inertia + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, 0.5 * (inertia + inertia.T)

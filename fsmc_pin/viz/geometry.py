"""What the arms look like: link geometry for bare URDFs, URDF meshes as binary meshcat triangles.

Robots with visual meshes in their URDF show those meshes; robots without
visual geometry (the paper's two arms) get simple link geometry from
:func:`link_geometry`: capsules between successive joint origins, spheres at
the joints, a quill along each prismatic axis, and a box at each point-mass
payload.

The arms are drawn with Pinocchio's :class:`pinocchio.visualize.MeshcatVisualizer`
(one instance per arm and per ghost), subclassed so that meshes are sent as
compact binary triangles (:func:`pin_visualizer_class`).
"""

from __future__ import annotations

import math
import warnings

import coal
import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.geometry import robot_geometry
from ..model.loading import RobotModelWarning

__all__ = ["end_effector_frame", "link_geometry"]

# Colours (r, g, b, a) of the simple link geometry.
_LINK_RGBA = (0.7, 0.7, 0.7, 1.0)
_JOINT_RGBA = (0.25, 0.25, 0.25, 1.0)
_MASS_RGBA = (0.85, 0.65, 0.13, 1.0)


def end_effector_frame(robot) -> int:
    """Id of the frame whose path is drawn: the last frame of the deepest joint.

    For the paper's arms this is the payload (two-link) or the quill tip
    (SCARA); for example-robot-data arms it is usually the tool frame
    (``tool0`` on the UR arms).
    """
    model = robot.model
    last_joint = max(f.parentJoint for f in model.frames)
    ids = [i for i, f in enumerate(model.frames) if f.parentJoint == last_joint]
    return ids[-1]


# ---------------------------------------------------------------------------
# Link geometry for robots without visual meshes
# ---------------------------------------------------------------------------


def _prismatic_axis(model: pin.Model, jid: int) -> np.ndarray | None:
    """Unit translation axis of joint ``jid`` in its own frame, or None if not prismatic."""
    jm = model.joints[jid]
    if jm.nv != 1 or jm.nq != 1:
        return None
    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    a = data.oMi[jid].copy()
    q1 = q0.copy()
    q1[jm.idx_q] += 1e-3
    pin.forwardKinematics(model, data, q1)
    rel = a.actInv(data.oMi[jid])
    if np.linalg.norm(rel.translation) < 1e-7:
        return None
    return rel.translation / np.linalg.norm(rel.translation)


def _segment_placement(p0: np.ndarray, p1: np.ndarray) -> pin.SE3:
    """Placement of a z-aligned shape centred between p0 and p1, its axis along p1 - p0."""
    d = p1 - p0
    length = np.linalg.norm(d)
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / length).matrix()
    return pin.SE3(rot, 0.5 * (p0 + p1))


def _reach(model: pin.Model, ee_frame: pin.Frame) -> float:
    """Sum of the joint offsets and the end-effector offset: the arm's reach [m]."""
    reach = sum(
        np.linalg.norm(model.jointPlacements[j].translation) for j in range(1, model.njoints)
    )
    return reach + np.linalg.norm(ee_frame.placement.translation)


def _quills(robot, reach: float) -> dict[int, tuple[np.ndarray, float]]:
    """Prismatic joint id -> (unit axis, quill length [m]) of every prismatic joint."""
    model = robot.model
    lo, hi = robot.position_limits
    strokes = {}
    for j in range(1, model.njoints):
        axis = _prismatic_axis(model, j)
        if axis is not None:
            iv = model.joints[j].idx_v
            stroke = hi[iv] - lo[iv] if np.isfinite(hi[iv] - lo[iv]) else np.inf
            strokes[j] = (axis, float(stroke))
    # A quill as long as a generous stroke would dwarf the arm: at most a
    # quarter of the reach of the rest of the arm.
    return {j: (axis, min(stroke, 0.25 * max(reach, 0.2))) for j, (axis, stroke) in strokes.items()}


def _add(geom: pin.GeometryModel, name: str, shape, joint, placement: pin.SE3, rgba) -> None:
    """Append one coloured geometry object attached to ``joint``."""
    obj = pin.GeometryObject(name, int(joint), placement, shape)
    obj.meshColor = np.asarray(rgba, dtype=float)
    geom.addGeometryObject(obj)


def _add_links(geom: pin.GeometryModel, model: pin.Model, ee_frame, strokes, r: float) -> None:
    """Capsules along the links (to the tip too), spheres at the joints, prismatic quills."""
    for j in range(1, model.njoints):
        parent = model.parents[j]
        p = model.jointPlacements[j].translation.copy()
        if np.linalg.norm(p) > 1e-6:
            _add(
                geom,
                f"link_{model.names[parent]}_{model.names[j]}",
                coal.Capsule(r, np.linalg.norm(p)),
                parent,
                _segment_placement(np.zeros(3), p),
                _LINK_RGBA,
            )
        name = f"joint_{model.names[j]}"
        _add(geom, name, coal.Sphere(1.5 * r), j, pin.SE3.Identity(), _JOINT_RGBA)
        if j in strokes:
            axis, stroke = strokes[j]
            # The quill slides with the joint: it reaches from the joint origin
            # back along the axis by the stroke, through the parent's tip.
            _add(
                geom,
                f"quill_{model.names[j]}",
                coal.Cylinder(0.6 * r, stroke),
                j,
                _segment_placement(np.zeros(3), -stroke * axis),
                _LINK_RGBA,
            )
    tip = ee_frame.placement.translation.copy()
    if np.linalg.norm(tip) > 1e-6:
        _add(
            geom,
            f"link_{model.names[ee_frame.parentJoint]}_tip",
            coal.Capsule(r, np.linalg.norm(tip)),
            ee_frame.parentJoint,
            _segment_placement(np.zeros(3), tip),
            _LINK_RGBA,
        )


def _add_point_masses(geom: pin.GeometryModel, model: pin.Model, r: float) -> None:
    """Boxes at the point masses: fixed child links with mass, bodies with no rotational inertia."""
    side = 3.0 * r
    for f in model.frames:
        if f.type == pin.FrameType.FIXED_JOINT and f.inertia.mass > 0:
            c = f.placement.act(f.inertia.lever)
            _add(
                geom,
                f"mass_{f.name}",
                coal.Box(side, side, side),
                f.parentJoint,
                pin.SE3(f.placement.rotation, c),
                _MASS_RGBA,
            )
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        if Y.mass > 0 and np.max(np.abs(Y.inertia)) < 1e-12 * max(1.0, Y.mass):
            _add(
                geom,
                f"mass_{model.names[j]}",
                coal.Box(side, side, side),
                j,
                pin.SE3(np.eye(3), Y.lever),
                _MASS_RGBA,
            )


def link_geometry(robot, radius: float | None = None) -> pin.GeometryModel:
    """Simple visual geometry for a robot that has none.

    Parameters
    ----------
    robot : Robot
        The arm.
    radius : float, optional
        Link radius [m]; by default 2.5 % of the arm's reach (0.01 .. 0.06 m).

    Returns
    -------
    pinocchio.GeometryModel
        Capsules from each joint origin to its children's origins (and to
        the end-effector frame), spheres at the joints, a quill along each
        prismatic axis (the joint's stroke, at most a quarter of the reach),
        a box at each point
        mass (a fixed child link with mass, or a body with no rotational
        inertia) and a flat base plate. Colours are set per object.
    """
    model = robot.model
    ee_frame = model.frames[end_effector_frame(robot)]
    reach = _reach(model, ee_frame)
    strokes = _quills(robot, reach)
    if radius is None:
        radius = float(np.clip(0.025 * max(reach, 1e-3), 0.01, 0.06))
    if not (math.isfinite(radius) and radius > 0):
        raise InputError(f"link radius={radius}: must be a number > 0 [m]")
    r = radius
    geom = pin.GeometryModel()
    _add(
        geom,
        "base_plate",
        coal.Box(4 * r, 4 * r, 0.5 * r),
        0,
        pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.25 * r])),
        _JOINT_RGBA,
    )
    _add_links(geom, model, ee_frame, strokes, r)
    _add_point_masses(geom, model, r)
    return geom


# ---------------------------------------------------------------------------
# URDF meshes and Pinocchio's MeshcatVisualizer
# ---------------------------------------------------------------------------


def _typed_array(values: np.ndarray, normalized: bool = False) -> dict:
    """A numpy array as a three.js buffer attribute (a msgpack typed-array extension)."""
    # Deferred: umsgpack is meshcat's dependency, needed only with a scene.
    import umsgpack

    codes = {
        np.dtype("<f4"): ("Float32Array", 0x17),
        np.dtype("<i2"): ("Int16Array", 0x13),
        np.dtype("<u2"): ("Uint16Array", 0x14),
        np.dtype("<u4"): ("Uint32Array", 0x16),
    }
    name, code = codes[values.dtype]
    return {
        "itemSize": values.shape[0],
        "type": name,
        "array": umsgpack.Ext(code, values.tobytes("F")),
        "normalized": normalized,
    }


def _mesh_classes():
    # Deferred: meshcat pulls in zmq, tornado and IPython; only a scene needs it.
    import meshcat.geometry as mg

    class IndexedMesh(mg.TriangularMeshGeometry):
        """A binary triangle mesh: int16 vertices in its bounding box, uint16 faces where they fit.

        Each coordinate is sent as a normalized int16 (-1 .. 1 across the
        mesh's bounding box: 1/65534 of its size, 1.5 micrometres on a
        0.1 m link); the box's centre and half-sizes are the object's
        matrix (:meth:`intrinsic_transform`), which the browser applies.
        No normals are sent: meshcat's page computes them
        (``computeVertexNormals``, area-weighted) for a mesh that has none.
        That is 6 bytes per vertex and 6 per triangle, instead of 24 and 12.
        """

        def __init__(self, vertices, faces):
            super().__init__(vertices, faces)
            v = np.asarray(vertices, dtype=float)
            lo, hi = v.min(axis=0), v.max(axis=0)
            self.center = 0.5 * (lo + hi)
            self.half = np.maximum(0.5 * (hi - lo), 1e-9)
            self.quantized = np.round((v - self.center) / self.half * 32767).astype("<i2")

        def intrinsic_transform(self):
            m = np.diag([*self.half, 1.0])
            m[:3, 3] = self.center
            # meshcat writes this matrix row by row; three.js reads it column by column.
            return m.T

        def lower(self, object_data):
            faces = self.faces.astype("<u2" if self.vertices.shape[0] <= 65535 else "<u4")
            return {
                "uuid": self.uuid,
                "type": "BufferGeometry",
                "data": {
                    "attributes": {"position": _typed_array(self.quantized.T, normalized=True)},
                    "index": _typed_array(faces.T),
                },
            }

    return IndexedMesh


def _indexed_mesh(geometry_object, cache: dict | None = None):
    """The BVH Pinocchio loaded for a mesh file, as compact binary meshcat geometry.

    Pinocchio's own MeshcatVisualizer inlines a ``.dae`` file as text (the
    UR5's visual meshes are 6.7 MB of XML, per arm); int16 vertices and
    uint16 faces are a small fraction of that (``IndexedMesh``). ``cache``
    (file, scale, size -> mesh) converts a file used by several parts once.
    """
    geom = geometry_object.geometry
    if not isinstance(geom, coal.BVHModelBase) or geom.num_tris == 0:
        return None
    scale = np.asarray(geometry_object.meshScale, dtype=float)
    key = (geometry_object.meshPath, tuple(scale), geom.num_vertices, geom.num_tris)
    if cache is not None and key in cache:
        return cache[key]
    vertices = np.asarray(geom.vertices(), dtype=float)
    # coal scaled the vertices by meshScale when it loaded the file, and Pinocchio's
    # visualizer scales every placement by meshScale again: undo the first, or a mesh
    # in millimetres (scale 0.001) is drawn 1000 times too small.
    if np.all(scale != 0):
        vertices = vertices / scale
    tris = (geom.tri_indices(k) for k in range(geom.num_tris))
    faces = np.array([(t[0], t[1], t[2]) for t in tris], dtype=np.uint32)
    mesh = _mesh_classes()(vertices, faces)
    if cache is not None:
        cache[key] = mesh
    return mesh


def pin_visualizer_class():
    """A fresh visualizer class: its mesh cache lives as long as the scene being built."""
    # Deferred: pinocchio.visualize imports meshcat and takes about a second.
    from pinocchio.visualize import MeshcatVisualizer

    class _Visualizer(MeshcatVisualizer):
        """Pinocchio's MeshcatVisualizer with meshes sent as binary triangles."""

        meshes: dict = {}

        def loadMeshFromFile(self, geometry_object):
            mesh = _indexed_mesh(geometry_object, self.meshes)
            return mesh if mesh is not None else super().loadMeshFromFile(geometry_object)

    return _Visualizer


def visual_models(robot):
    """(visual model, ghost model): meshes when the URDF has them, else link geometry.

    The ghost uses the collision meshes when they exist (they are coarse, so
    the translucent ghost costs little), else the same model as the arm. A
    mesh that cannot be found is drawn as a simple shape spanning its link,
    with one warning for the robot (:func:`~fsmc_pin.model.geometry.robot_geometry`).
    """
    geometry = robot_geometry(robot)
    if geometry.missing:
        warnings.warn(
            f"robot '{robot.name}': {len(geometry.missing)} mesh file(s) not found or "
            f"unreadable, the first '{geometry.missing[0]}'; {geometry.replaced} part(s) "
            "drawn as simple shapes "
            "instead: give the folder their package:// URIs resolve against with "
            "--package-dir DIR",
            RobotModelWarning,
            stacklevel=2,
        )
    visual, collision = geometry.visual, geometry.collision
    if visual.ngeoms == 0:
        geom = link_geometry(robot)
        return geom, geom
    ghost = collision if collision.ngeoms > 0 else visual
    return visual, ghost


def load_geometry(viz, **kwargs) -> None:
    """``viz.loadViewerModel(**kwargs)``, failing where Pinocchio only warns.

    Pinocchio turns a geometry it cannot load into a warning and leaves the
    part out; a viewer that silently misses a link would mislead.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viz.loadViewerModel(**kwargs)
    for w in caught:
        text = str(w.message)
        if "geometry object" in text:
            raise InputError(f"viewer: {text.splitlines()[0]} ({' '.join(text.split()[-8:])})")
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)

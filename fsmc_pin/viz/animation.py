"""Key frames as compact arrays: what the arms do, recorded from Pinocchio's own placements.

Pinocchio's ``MeshcatVisualizer.display(q)`` writes the placement of every
geometry object to ``self.viewer[name].set_transform(T)``. While key frames
are recorded, ``viewer`` is a :class:`Recorder`, which keeps those matrices
instead of moving the scene; :class:`CompactAnimation` then turns each
object's matrices into three.js key-frame tracks.

meshcat's own :class:`meshcat.animation.Animation` sends every key as a
``{"time": t, "value": [...]}`` map (about 70 bytes per object and frame
for a position and a quaternion); three.js also reads a track given as two
flat arrays, ``times`` and ``values``, which are sent here as binary
float32 (28 bytes of values per object and frame, plus the times). A track
whose value never changes (a part that does not move, a constant mesh
scale) keeps its first and last key only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CompactAnimation", "Recorder", "quaternions", "float32_array"]


def float32_array(values) -> object:
    """``values`` as a msgpack typed-array extension (three.js ``Float32Array``)."""
    # Deferred: umsgpack is meshcat's dependency, needed only with a scene.
    import umsgpack

    return umsgpack.Ext(0x17, np.ascontiguousarray(values, dtype="<f4").tobytes())


class _Node:
    """``recorder[name]``: keeps what Pinocchio sets for one scene node."""

    __slots__ = ("_matrices",)

    def __init__(self, matrices: list):
        self._matrices = matrices

    def set_transform(self, matrix) -> None:
        self._matrices.append(np.array(matrix, dtype=float))


class Recorder:
    """Stands in for a meshcat Visualizer: keeps the matrices set on each node, in call order.

    Parameters
    ----------
    vis : meshcat.Visualizer
        The scene whose node paths are recorded (``/meshcat/<name>``).
    """

    def __init__(self, vis):
        self._root = vis.path.lower().rstrip("/")
        self.matrices: dict[str, list[np.ndarray]] = {}

    def __getitem__(self, name: str) -> _Node:
        path = f"{self._root}/{name.strip('/')}"
        return _Node(self.matrices.setdefault(path, []))


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices, shape (n, 3, 3) -> (n, 4).

    Shepperd's method, row by row on the largest of the trace and the
    diagonal; consecutive quaternions are kept in the same hemisphere, so
    that interpolating between key frames takes the short way.
    """
    m = np.asarray(rotations, dtype=float)
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = (
        (m[:, i, 0], m[:, i, 1], m[:, i, 2]) for i in range(3)
    )
    trace = m00 + m11 + m22
    case = np.argmax(np.stack([trace, m00, m11, m22], axis=1), axis=1)
    s = [
        2.0 * np.sqrt(np.maximum(x, 1e-300))
        for x in (1.0 + trace, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22)
    ]
    options = [
        ((m21 - m12) / s[0], (m02 - m20) / s[0], (m10 - m01) / s[0], 0.25 * s[0]),
        (0.25 * s[1], (m01 + m10) / s[1], (m02 + m20) / s[1], (m21 - m12) / s[1]),
        ((m01 + m10) / s[2], 0.25 * s[2], (m12 + m21) / s[2], (m02 - m20) / s[2]),
        ((m02 + m20) / s[3], (m12 + m21) / s[3], 0.25 * s[3], (m10 - m01) / s[3]),
    ]
    q = np.empty((m.shape[0], 4))
    for k, comps in enumerate(options):
        rows = case == k
        q[rows] = np.stack(comps, axis=1)[rows]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    if q.shape[0] > 1:
        flips = np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]))
        flips[flips == 0] = 1.0
        q[1:] *= np.cumprod(flips)[:, None]
    return q


def _track(name: str, kind: str, frames: np.ndarray, values: np.ndarray) -> dict:
    """One three.js key-frame track; a constant one keeps its first and last key."""
    values = np.asarray(values, dtype=np.float32)
    if frames.size > 2 and np.all(values == values[0]):
        frames, values = frames[[0, -1]], values[[0, -1]]
    return {
        "name": name,
        "type": kind,
        "times": float32_array(frames),
        "values": float32_array(values.reshape(-1)),
    }


class CompactAnimation:
    """A meshcat animation whose tracks are float32 ``times`` / ``values`` arrays.

    It stands in for :class:`meshcat.animation.Animation` in
    ``Visualizer.set_animation``: only :meth:`lower` is called.

    Parameters
    ----------
    fps : float
        Key frames per second: frame numbers divided by it are the times [s].
    """

    def __init__(self, fps: float):
        self.fps = float(fps)
        self.clips: dict[str, list[dict]] = {}

    def add(self, path: str, frames, matrices) -> None:
        """Record the node ``path`` at ``frames`` (frame numbers) given 4x4 ``matrices``.

        Pinocchio folds mesh scales into the matrices it sets; the scale is
        split off into its own track (kept only when it is not 1).
        """
        frames = np.asarray(frames, dtype=float)
        m = np.asarray(matrices, dtype=float)
        if m.shape != (frames.size, 4, 4):
            raise ValueError(f"{path}: {m.shape[0]} matrices for {frames.size} frames")
        scale = np.linalg.norm(m[:, :3, :3], axis=1)  # column norms, shape (n, 3)
        rot = m[:, :3, :3] / scale[:, None, :]
        tracks = [
            _track(".position", "vector3", frames, m[:, :3, 3]),
            _track(".quaternion", "quaternion", frames, quaternions(rot)),
        ]
        if np.any(np.abs(scale - 1.0) > 1e-9):
            tracks.append(_track(".scale", "vector3", frames, scale))
        self.clips[path] = tracks

    def lower(self) -> list[dict]:
        return [
            {"path": path, "clip": {"fps": self.fps, "name": "default", "tracks": tracks}}
            for path, tracks in self.clips.items()
        ]

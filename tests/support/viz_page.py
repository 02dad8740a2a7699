"""Reading the viewer's exported page as the browser does: its commands, animation and meshes.

The page (fsmc_pin/viz/static.py) inlines each meshcat command as
``fsmcCommand("<base64 msgpack>");`` and shares repeated arrays
(``{"fsmcDef": id, "v": array}`` once, ``{"fsmcRef": id}`` after). These
helpers decode it without the viewer's code, following the formats the
browser reads: msgpack typed arrays, three.js key-frame tracks
(``times`` / ``values``), normalized int16 positions and column-major
object matrices.
"""

from __future__ import annotations

import base64
import re

import numpy as np
import umsgpack

_DTYPES = {0x13: "<i2", 0x14: "<u2", 0x16: "<u4", 0x17: "<f4"}


def typed(ext) -> np.ndarray:
    """A msgpack typed-array extension as the browser reads it (Float32Array, ...)."""
    return np.frombuffer(ext.data, dtype=_DTYPES[ext.type])


def _resolve(x, shared: dict):
    """What the page's script does with shared arrays: the first is kept, later ones refer to it."""
    if isinstance(x, dict):
        if "fsmcDef" in x:
            assert x["fsmcDef"] not in shared, "an array defined twice"
            shared[x["fsmcDef"]] = x["v"]
            return x["v"]
        if "fsmcRef" in x:
            assert x["fsmcRef"] in shared, "a reference before its array"
            return shared[x["fsmcRef"]]
        return {k: _resolve(v, shared) for k, v in x.items()}
    if isinstance(x, list):
        return [_resolve(v, shared) for v in x]
    return x


def raw_commands(html: str) -> list[tuple[int, dict]]:
    """(encoded size [bytes], command) of each command inlined in a static page, in order."""
    blobs = re.findall(r'fsmcCommand\("([^"]+)"\);', html)
    assert blobs, "no inlined meshcat commands"
    return [(len(b), umsgpack.unpackb(base64.b64decode(b))) for b in blobs]


def commands(html: str) -> list[dict]:
    """The meshcat commands inlined in a static page, decoded, shared arrays put back."""
    shared: dict = {}
    return [_resolve(c, shared) for _, c in raw_commands(html)]


def clips(cmds) -> dict:
    """path -> (fps, {track name: (times [frames], values)}) of the page's animation."""
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1
    out = {}
    for a in anims[0]["animations"]:
        clip = a["clip"]
        tracks = {}
        for t in clip["tracks"]:
            times = typed(t["times"]).astype(float)
            tracks[t["name"]] = (times, typed(t["values"]).astype(float).reshape(times.size, -1))
        out[a["path"]] = (clip["fps"], tracks)
    return out


def mesh_vertices(cmd) -> np.ndarray:
    """The vertices of a mesh ``set_object`` command in its node's frame, as three.js draws them.

    A normalized int16 attribute is divided by 32767 (WebGL); the object's
    matrix is read column by column (three.js ``Matrix4.fromArray``).
    """
    obj = cmd["object"]
    attr = obj["geometries"][0]["data"]["attributes"]["position"]
    v = typed(attr["array"]).astype(float).reshape(-1, 3)
    if attr["normalized"]:
        v = np.maximum(v / 32767.0, -1.0)
    m = np.array(obj["object"]["matrix"], dtype=float).reshape(4, 4, order="F")
    return v @ m[:3, :3].T + m[:3, 3]


def node_command(cmds, path_end: str) -> dict:
    (cmd,) = [c for c in cmds if c["type"] == "set_object" and c["path"].endswith(path_end)]
    return cmd

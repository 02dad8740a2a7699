"""Write a synthetic N-joint arm with mesh links, and a viewer scenario for it.

The viewer's size checks (tests/viz/test_meshes.py) and docs/viewer.md use it as a
stand-in for a long modular arm: a chain of ``--joints`` revolute joints
(axes alternating y, x), 0.1 m apart, each link drawn by the same mesh file
(an ellipsoid of ``20 * 4**subdivisions`` triangles) for its visual and its
collision geometry, as modular arms ship. ``--distinct`` gives every link
its own mesh file instead (each slightly different), the case where no mesh
is shared between links.

    python tests/data/make_chain_arm.py OUT_DIR [--joints 44] [--subdivisions 4] [--distinct]

writes the package folder ``OUT_DIR/chain_arm/``: ``chainN.urdf``, its mesh
file(s) in ``meshes/`` (``package://chain_arm/meshes/...``, which resolves
against OUT_DIR: load_robot searches the URDF's parent folders) and
``chainN_view.toml``, 20 s of smc and ctc tracking a multisine.
"""

from __future__ import annotations

import argparse
from pathlib import Path

LINK = 0.1  # [m] between successive joints


def mesh(subdivisions: int, k: int = 0):
    """The link's mesh: an ellipsoid around the link; ``k`` > 0 makes another one.

    Another one is slightly wider, and its triangles come in another order,
    so that it shares neither its vertices nor its faces with the others.
    """
    import numpy as np
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    if k:
        order = np.random.default_rng(k).permutation(len(m.faces))
        m = trimesh.Trimesh(m.vertices, m.faces[order], process=False)
    m.apply_scale((0.03 + 0.0002 * k, 0.03, 0.06))
    m.apply_translation((0.0, 0.0, 0.5 * LINK))
    return m


def urdf_text(n: int, mesh_names: list[str]) -> str:
    """The URDF of the chain: link i carries mesh_names[i] as its visual and collision."""
    parts = [f'<robot name="chain{n}">', '<link name="base"/>']
    for i in range(n):
        uri = f"package://chain_arm/meshes/{mesh_names[i]}"
        parts.append(
            f'<link name="l{i}"><inertial><mass value="0.2"/><origin xyz="0 0 0.05"/>'
            '<inertia ixx="2e-4" iyy="2e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>'
            f'<visual><geometry><mesh filename="{uri}"/></geometry></visual>'
            f'<collision><geometry><mesh filename="{uri}"/></geometry></collision></link>'
        )
    for i in range(n):
        parent = "base" if i == 0 else f"l{i - 1}"
        z = 0.0 if i == 0 else LINK
        axis = "0 1 0" if i % 2 == 0 else "1 0 0"
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="0 0 {z}"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>'
        )
    parts.append("</robot>")
    return "\n".join(parts)


def scenario_text(n: int) -> str:
    """A 20 s viewer scenario: smc and ctc on a multisine over the first joints."""
    terms = ", ".join(f"[{j}, 0.3, {0.5 + 0.1 * j:.1f}, 0.0]" for j in range(min(n, 6)))
    zeros = "[" + ", ".join(["0.0"] * n) + "]"
    return f"""# A synthetic {n}-joint chain with mesh links (tests/data/make_chain_arm.py),
# for the viewer's size measurements; not an experiment of the paper.
name = "chain{n}_view"
description = "{n}-joint chain with mesh links (viewer size check)"
duration = 20.0

[robot]
spec = "chain{n}.urdf"
locked_joints = []
coulomb_velocity_scale = 0.0

[perturbation]
mass = 0.1
inertia = 0.1
friction = 0.0
seed = "none"

[disturbance]
kind = "none"

[reference]
kind = "multisine"
offset = {zeros}
terms = [{terms}]

[initial]
q0 = {zeros}
v0 = 0.0

[simulation]
dt = 0.001
substeps = 1
saturate = false
noise_q = 0.0
noise_v = 0.0
noise_seed = "none"

# Model-based laws: the distal links weigh little, so joint-space gains a
# model-free law could use on the base joints make the tip stiff.
[controllers.smc]
kp = 100.0
kd = 20.0
k = 5.0

[controllers.ctc]
kp = 100.0
kd = 20.0
"""


def write_chain_arm(out: Path, joints: int = 44, subdivisions: int = 4, distinct=False) -> Path:
    """Write the package ``out/chain_arm`` (the arm, its meshes, its scenario); returns the URDF."""
    out = Path(out) / "chain_arm"
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    if distinct:
        names = [f"link{i}.stl" for i in range(joints)]
        for i, name in enumerate(names):
            mesh(subdivisions, i).export(out / "meshes" / name)
    else:
        names = ["module.stl"] * joints
        mesh(subdivisions).export(out / "meshes" / "module.stl")
    urdf = out / f"chain{joints}.urdf"
    urdf.write_text(urdf_text(joints, names))
    (out / f"chain{joints}_view.toml").write_text(scenario_text(joints))
    return urdf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="folder to write the package chain_arm/ in")
    parser.add_argument("--joints", type=int, default=44)
    parser.add_argument("--subdivisions", type=int, default=4, help="mesh: 20 * 4**N triangles")
    parser.add_argument("--distinct", action="store_true", help="one mesh file per link")
    args = parser.parse_args()
    print(write_chain_arm(args.out, args.joints, args.subdivisions, args.distinct))


if __name__ == "__main__":
    main()

"""The small URDF files the tests write: one builder, so that no test keeps its own template.

Parts, each an XML string: :func:`inertial`, :func:`link`, :func:`joint`,
joined into a file by :func:`robot` and written by :func:`write`. Whole arms
whose dynamics the tests know in closed form: :func:`slider` (a cart on a
prismatic joint) and :func:`one_joint` (one revolute joint, its centre of
mass along x). :data:`ARM` is the two-link arm of the bad-inputs catalogue
(tests/support/bad_inputs/cases_models.py), which :func:`edited_arm` changes
one attribute at a time.

Numbers are written as Python prints them (``1.0`` stays ``1.0``), so a test
that edits a file's text finds the value it passed.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "ARM",
    "J2",
    "L2",
    "edited_arm",
    "inertial",
    "joint",
    "link",
    "one_joint",
    "robot",
    "slider",
    "write",
]


def _origin(xyz, rpy=None) -> str:
    return f'<origin xyz="{xyz}"' + ("" if rpy is None else f' rpy="{rpy}"') + "/>"


def inertial(mass, xyz=None, diag=(0.01, 0.01, 0.01), off=(0, 0, 0), rpy=None) -> str:
    """``<inertial>``: mass [kg], centre of mass ``xyz`` (none: the frame's origin), the
    inertia's diagonal ``diag`` and off-diagonal ``off`` = (ixy, ixz, iyz) [kg m^2]."""
    ixx, iyy, izz = diag
    ixy, ixz, iyz = off
    origin = "" if xyz is None else _origin(xyz, rpy)
    return (
        f'<inertial>{origin}<mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>'
        "</inertial>"
    )


def link(name: str, *inner: str) -> str:
    """``<link>`` holding ``inner`` (an inertial, visuals...); ``<link name=".."/>`` if none."""
    body = "".join(inner)
    return f'<link name="{name}">{body}</link>' if body else f'<link name="{name}"/>'


def joint(
    name: str,
    parent: str,
    child: str,
    kind: str = "revolute",
    *,
    xyz=None,
    rpy=None,
    axis="0 0 1",
    limit=True,
    lower=-1.0,
    upper=1.0,
    effort=10.0,
    velocity=1.0,
    damping=None,
    friction=None,
    extra: str = "",
) -> str:
    """``<joint>`` from ``parent`` to ``child``: ``<origin>`` if ``xyz`` is given, ``<axis>``
    unless ``axis`` is None, ``<limit>`` if ``limit``, ``<dynamics>`` if damping or friction
    is given, then ``extra`` (a ``<mimic>``...). A fixed joint: ``axis=None, limit=False``."""
    parts = [f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>']
    if xyz is not None:
        parts.append(_origin(xyz, rpy))
    if axis is not None:
        parts.append(f'<axis xyz="{axis}"/>')
    if limit:
        parts.append(
            f'<limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="{velocity}"/>'
        )
    if damping is not None or friction is not None:
        parts.append(f'<dynamics damping="{damping or 0}" friction="{friction or 0}"/>')
    parts.append(f"{extra}</joint>")
    return "".join(parts)


def robot(name: str, *parts: str) -> str:
    """The file: ``<robot name=..>`` with ``parts`` (links, joints, anything), one a line."""
    return "\n".join(['<?xml version="1.0"?>', f'<robot name="{name}">', *parts, "</robot>", ""])


def write(folder, name: str, text: str) -> Path:
    """Write ``text`` to ``folder/name``; returns the path."""
    path = Path(folder) / name
    path.write_text(text)
    return path


# -- arms with closed-form dynamics ---------------------------------------------------------


def slider(mass=2.0, damping=0.5, friction=0.0, effort=1000.0) -> str:
    """A cart of ``mass`` [kg] on a prismatic joint along x (no gravity along it):
    ``mass q'' = tau - damping q' - friction sgn(q')``, position +-5 m, speed 10 m/s."""
    return robot(
        "slider",
        link("base"),
        joint(
            "slide",
            "base",
            "cart",
            "prismatic",
            axis="1 0 0",
            lower=-5,
            upper=5,
            effort=effort,
            velocity=10,
            damping=damping,
            friction=friction,
        ),
        link("cart", inertial(mass)),
    )


def one_joint(
    axis="0 0 1",
    *,
    mass=2.0,
    com=0.5,
    inertia=0.01,
    effort=100.0,
    velocity=2.0,
    lower=-1.0,
    upper=1.0,
) -> str:
    """One revolute joint ``j`` about ``axis``; its body ``arm`` has its centre of mass
    ``com`` [m] along x and the inertia ``inertia`` about its y and z axes (0.01 about x):
    about z, M = inertia + mass com^2 and no gravity; about y, G = mass g com cos(q)."""
    return robot(
        "one_joint",
        link("base"),
        link("arm", inertial(mass, f"{com} 0 0", diag=(0.01, inertia, inertia))),
        joint(
            "j",
            "base",
            "arm",
            axis=axis,
            lower=lower,
            upper=upper,
            effort=effort,
            velocity=velocity,
        ),
    )


# -- the catalogue's two-link arm --------------------------------------------------------

#: Two revolute joints about y, 1 m links of 1 kg, damping and friction 0.1; the text
#: the catalogue's URDF cases edit (the markers :data:`J2`, :data:`L2` find joint2, link2).
ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="10"/>
    <dynamics damping="0.1" friction="0.1"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><geometry><box size="1 0.1 0.1"/></geometry></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="10"/>
    <dynamics damping="0.1" friction="0.1"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
</robot>
"""

J2, L2 = 'name="joint2"', 'name="link2"'


def edited_arm(after: str, old: str, new: str) -> str:
    """:data:`ARM` with the first ``old`` after the marker ``after`` replaced by ``new``."""
    i = ARM.index(after)
    j = ARM.index(old, i)
    return ARM[:j] + new + ARM[j + len(old) :]

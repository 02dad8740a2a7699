"""Checks of a URDF file before Pinocchio sees it: every numeric attribute, the tree.

urdfdom (Pinocchio's URDF parser) accepts some faults silently (a NaN in an
``<inertial><origin>`` drops the link's mass) and reports others with lines
of its own on stderr. :func:`validate_urdf` parses the file with the
standard XML parser and refuses, with one line naming the file, the link or
joint and the attribute, anything fsmc_pin cannot model faithfully:

- malformed XML, a root other than ``<robot>``, a link or joint without a
  name or with a duplicate name, a joint whose parent or child link does not
  exist, a link that is the child of two joints, more than one root link, a
  loop;
- a floating, planar or unknown joint type;
- an attribute that is not the right count of finite numbers: ``<origin xyz
  rpy>`` (3 each, [m] and [rad]), ``<axis xyz>`` (3, not zero), ``<limit
  lower upper effort velocity>``, ``<dynamics damping friction>``,
  ``<mimic multiplier offset>``, ``<mass value>``, ``<inertia ixx..izz>``,
  the geometry sizes of ``<visual>`` and ``<collision>``;
- a revolute or prismatic joint without ``<limit>`` (urdfdom requires one),
  ``lower > upper``, a negative effort [N m or N] or velocity limit
  [rad/s or m/s], negative damping [N m s/rad] or friction [N m];
- a mass [kg] that is negative, or zero while the inertia is not (a
  massless placeholder link must have a zero inertia as well);
- an inertia [kg m^2] that is not physically possible: its principal moments
  must satisfy the triangle inequality ``I1 + I2 >= I3`` (which implies
  positive semi-definiteness).

``<mimic>`` joints are recorded, not refused here: a mimic joint can be
locked (with its master), see :func:`fsmc_pin.model.urdf.check_locks`.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RobotModelError

__all__ = [
    "JointInfo",
    "UrdfInfo",
    "inertia_faults",
    "inertia_matrix",
    "read_urdf",
    "urdf_text",
    "validate_urdf",
    "welded_links",
]

_MOVING = ("revolute", "continuous", "prismatic")
# The namespace read_urdf declares an undeclared prefix P under: this, then P.
_PLACEHOLDER_NS = "urn:fsmc-pin:undeclared:"
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
# Relative slack of the inertia checks (URDFs exported from CAD round their digits).
_INERTIA_RTOL = 1e-6


@dataclass
class JointInfo:
    """What the checks read of one ``<joint>``.

    Attributes
    ----------
    name, type : str
        As in the file.
    lower, upper : float or None
        ``<limit>`` position range [rad or m] of a revolute or prismatic joint.
    damping, friction : float
        ``<dynamics>`` coefficients [N m s/rad or N s/m; N m or N] (0 if absent).
    mimic : str or None
        The joint named by ``<mimic joint=...>``.
    mimic_multiplier, mimic_offset : float
        ``<mimic multiplier offset>``: this joint's position is ``multiplier *
        leader + offset`` (1 and 0 if absent).
    """

    name: str
    type: str
    lower: float | None = None
    upper: float | None = None
    damping: float = 0.0
    friction: float = 0.0
    mimic: str | None = None
    mimic_multiplier: float = 1.0
    mimic_offset: float = 0.0


@dataclass
class UrdfInfo:
    """The validated file: its root element and its joints by name."""

    path: Path
    root: ET.Element
    joints: dict[str, JointInfo] = field(default_factory=dict)


def read_urdf(path: Path) -> tuple[ET.Element, list[str]]:
    """The root element of the URDF at ``path``, and notes on what was tolerated.

    An XML prefix the file uses but never declares (``drake:``, ``sensor:``;
    urdfdom ignores them) is declared here under a placeholder namespace,
    with a note, instead of refusing the file as malformed XML.

    Raises
    ------
    RobotModelError
        Malformed XML or an unreadable file, naming it.
    """
    try:
        text = Path(path).read_bytes().decode("utf-8", "replace")
    except OSError as exc:
        raise RobotModelError(f"{path}: cannot be read ({exc.strerror})") from None
    notes: list[str] = []
    try:
        return ET.fromstring(text), notes
    except ET.ParseError as exc:
        error = exc
    prefixes = _undeclared_prefixes(text)
    if "unbound prefix" in str(error) and prefixes:
        declared = " ".join(f'xmlns:{p}="{_PLACEHOLDER_NS}{p}"' for p in prefixes)
        patched = re.sub(r"<robot\b", "<robot " + declared, text, count=1)
        try:
            root = ET.fromstring(patched)
        except ET.ParseError:
            root = None
        if root is not None:
            names = ", ".join(f"{p}:" for p in prefixes)
            notes.append(
                f"{path}: undeclared XML prefixes {names} tolerated (their elements and "
                "attributes are ignored, as urdfdom ignores them)"
            )
            return root, notes
    raise RobotModelError(f"{path}: malformed XML ({error})") from None


def urdf_text(root: ET.Element) -> str:
    """The URDF text of a parsed (possibly repaired) ``root`` from :func:`read_urdf`.

    Prefixes it declared under placeholder namespaces are written back with
    their own names, so that urdfdom reads the text as it read the file.
    """
    marker = "{" + _PLACEHOLDER_NS
    for el in root.iter():
        for name in [el.tag, *el.attrib]:
            if isinstance(name, str) and name.startswith(marker):
                prefix = name[len(marker) :].partition("}")[0]
                ET.register_namespace(prefix, _PLACEHOLDER_NS + prefix)
    return ET.tostring(root, encoding="unicode")


def _undeclared_prefixes(text: str) -> list[str]:
    """Prefixes used as ``<p:tag`` or ``p:attr=`` in ``text`` and declared nowhere."""
    used = set(re.findall(r"</?([A-Za-z_][\w.-]*):[A-Za-z_]", text))
    used |= set(re.findall(r"\s([A-Za-z_][\w.-]*):[A-Za-z_][\w.-]*\s*=", text))
    declared = set(re.findall(r"xmlns:([A-Za-z_][\w.-]*)\s*=", text))
    return sorted(used - declared - {"xmlns", "xml"})


def validate_urdf(path: Path, root: ET.Element | None = None, locked=()) -> UrdfInfo:
    """Parse the URDF and refuse what fsmc_pin cannot model faithfully.

    Parameters
    ----------
    path : Path
        The URDF file.
    root : Element, optional
        Its parsed (possibly repaired, see :mod:`.repairs`) root element;
        read from ``path`` when not given.
    locked : collection of str
        Joints that will be locked: a joint that moves no mass is a fault
        only if it is not among them.

    Returns
    -------
    UrdfInfo
        The root element and the joints (type, limits, friction, mimic).

    Raises
    ------
    RobotModelError
        One line naming the file and every fault found in it: the link or
        joint, the attribute, and the repair that fixes it where there is one
        (see the module docstring for the list).
    """
    if root is None:
        root, _ = read_urdf(path)
    if root.tag != "robot":
        raise RobotModelError(f"{path}: the root element is <{root.tag}>, not <robot>")
    if not root.get("name"):
        raise RobotModelError(f"{path}: <robot> has no name attribute")
    links = _names(path, root, "link")
    faults = _Faults(path)
    welded = welded_links(root)
    for link in root.findall("link"):
        where = f"{path}: link '{link.get('name')}'"
        faults.attempt(_check_inertial, where, link, link.get("name") in welded)
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                faults.attempt(_check_visual, f"{where} <{tag}>", el)
    info = UrdfInfo(path, root)
    for name in _names(path, root, "joint"):
        info.joints[name] = None  # reserve the order
    for joint in root.findall("joint"):
        info.joints[joint.get("name")] = faults.attempt(_check_joint, path, joint, links)
    for j in info.joints.values():
        if j is not None and j.mimic is not None:
            if j.mimic not in info.joints or j.mimic == j.name:
                faults.add(f"joint '{j.name}': <mimic joint=\"{j.mimic}\">: no such other joint")
    if None not in info.joints.values() and faults.attempt(_check_tree, path, root, links) == 0:
        for name, geometry in _massless_joints(root, info, set(locked)):
            fix = (
                "repair inertia_from_geometry (from their geometry) or bound_mass=KG with "
                "bound_inertia=KG_M2"
                if geometry
                else "repair bound_mass=KG with bound_inertia=KG_M2 (they have no geometry "
                "to take it from)"
            )
            faults.add(
                f"joint '{name}': moves nothing massive (no link it carries has a mass): "
                f"give them one, or {fix}"
            )
    faults.raise_if_any()
    return info


class _Faults:
    """The faults of one file, gathered so that all are named in one message."""

    def __init__(self, path: Path):
        self.path = path
        self.items: list[str] = []

    def add(self, text: str) -> None:
        prefix = f"{self.path}: "
        self.items.append(text[len(prefix) :] if text.startswith(prefix) else text)

    def attempt(self, check, *args):
        """``check(*args)``, or None with its fault recorded."""
        try:
            return check(*args)
        except RobotModelError as exc:
            self.add(str(exc))
            return None

    def raise_if_any(self) -> None:
        if len(self.items) == 1:
            raise RobotModelError(f"{self.path}: {self.items[0]}")
        if self.items:
            raise RobotModelError(
                f"{self.path}: {len(self.items)} faults: " + "; ".join(_grouped(self.items))
            )


def _grouped(items: list[str]) -> list[str]:
    """Faults that differ only by the link or joint named, as one: ``joints 'a', 'b': ...``."""
    groups: dict[tuple, list[str]] = {}
    for item in items:
        m = re.match(r"(link|joint) '([^']*)': (.*)", item)
        key = (m.group(1), m.group(3)) if m else (None, item)
        groups.setdefault(key, []).append(m.group(2) if m else "")
    out = []
    for (kind, rest), names in groups.items():
        if kind is None or len(names) == 1:
            out.append(rest if kind is None else f"{kind} '{names[0]}': {rest}")
        else:
            out.append(f"{kind}s " + ", ".join(f"'{n}'" for n in names) + f": {rest}")
    return out


def welded_links(root: ET.Element) -> set[str]:
    """The root link and the links fixed to it through ``fixed`` joints only.

    Their mass and inertia never enter the dynamics of a fixed-base arm.
    """
    parent_of, fixed = {}, {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        parent_of[child.get("link")] = parent.get("link")
        fixed[child.get("link")] = joint.get("type") == "fixed"
    names = [link.get("name") for link in root.findall("link")]
    out = set()
    for name in names:
        seen, link = set(), name
        while link in parent_of and fixed[link] and link not in seen:
            seen.add(link)
            link = parent_of[link]
        if link not in parent_of:
            out.add(name)
    return out


def _names(path: Path, root: ET.Element, tag: str) -> list[str]:
    """Names of the ``<tag>`` children; refuses a missing or duplicate name."""
    names = []
    for el in root.findall(tag):
        name = el.get("name")
        if not name:
            raise RobotModelError(f"{path}: a <{tag}> has no name attribute")
        if name in names:
            raise RobotModelError(f"{path}: {tag} '{name}' is defined twice")
        names.append(name)
    return names


def _floats(where: str, el: ET.Element, attr: str, n: int, default=None, required=False):
    """The ``n`` finite numbers of attribute ``attr`` of ``el`` (a list), or ``default``.

    Raises
    ------
    RobotModelError
        ``"{where}: <tag attr="raw">: ..."`` if the attribute is required and
        missing, or is not ``n`` finite numbers.
    """
    raw = el.get(attr)
    if raw is None:
        if required:
            raise RobotModelError(f"{where}: <{el.tag}> has no '{attr}' attribute")
        return default
    parts = raw.split()
    head = f'{where}: <{el.tag} {attr}="{raw}">'
    if len(parts) != n:
        raise RobotModelError(f"{head}: expected {n} number{'s' if n > 1 else ''}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise RobotModelError(f"{head}: not a number") from None
    if not all(math.isfinite(v) for v in vals):
        raise RobotModelError(f"{head}: not a finite number")
    return vals


def _scalar(where, el, attr, default=None, required=False, minimum=None, strict=False):
    """One finite number of ``el``, optionally >= (or >, with ``strict``) ``minimum``."""
    vals = _floats(where, el, attr, 1, default=None, required=required)
    if vals is None:
        return default
    value = vals[0]
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        op = ">" if strict else ">="
        raise RobotModelError(
            f'{where}: <{el.tag} {attr}="{el.get(attr)}">: must be {op} {minimum:g}'
        )
    return value


def _check_origin(where: str, parent: ET.Element) -> None:
    origin = parent.find("origin")
    if origin is not None:
        _floats(where, origin, "xyz", 3)
        _floats(where, origin, "rpy", 3)


def _check_inertial(where: str, link: ET.Element, welded: bool) -> None:
    inertial = link.find("inertial")
    if inertial is not None:
        _check_origin(f"{where} <inertial>", inertial)
        mass_el = inertial.find("mass")
        if mass_el is None:
            raise RobotModelError(f"{where}: <inertial> has no <mass>")
        mass = _scalar(where, mass_el, "value", required=True, minimum=0.0)
        inertia_el = inertial.find("inertia")
        if inertia_el is None:
            raise RobotModelError(f"{where}: <inertial> has no <inertia>")
        _check_inertia(where, inertia_el, mass, welded)


def _check_visual(where: str, el: ET.Element) -> None:
    _check_origin(where, el)
    _check_geometry(where, el.find("geometry"))


def inertia_matrix(where: str, el: ET.Element) -> np.ndarray:
    """The 3x3 matrix [kg m^2] of an ``<inertia ixx .. izz>`` element."""
    v = {k: _floats(where, el, k, 1, required=True)[0] for k in _INERTIA_KEYS}
    return np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )


def inertia_faults(mat: np.ndarray) -> tuple[bool, bool]:
    """(not positive semi-definite, violates the triangle inequality), with the checks' slack."""
    eig = np.linalg.eigvalsh(mat)
    slack = _INERTIA_RTOL * max(abs(eig[-1]), 1e-12)
    return bool(eig[0] < -slack), bool(eig[0] + eig[1] < eig[2] - slack)


def _check_inertia(where: str, el: ET.Element, mass: float, welded: bool = False) -> None:
    mat = inertia_matrix(where, el)
    if mass == 0 and np.any(mat != 0):
        if welded:  # a static base's inertia never enters a fixed-base model's dynamics
            return
        raise RobotModelError(
            f'{where}: <mass value="0"> with a non-zero <inertia>: a massless link '
            "must have a zero inertia (or give its mass > 0 [kg]; repair "
            "massless_links zeroes it, bound_mass=KG gives it a mass)"
        )
    not_psd, not_triangle = inertia_faults(mat)
    eig = np.linalg.eigvalsh(mat)
    if not_psd:
        raise RobotModelError(
            f"{where}: <inertia> is not positive semi-definite "
            f"(smallest principal moment {eig[0]:.3g} kg m^2; repair balance_inertia)"
        )
    if not_triangle:
        excess = (eig[2] - eig[0] - eig[1]) / max(eig[0] + eig[1], 1e-300)
        raise RobotModelError(
            f"{where}: <inertia> is not physically possible: its principal moments "
            f"{eig[0]:.4g}, {eig[1]:.4g}, {eig[2]:.4g} kg m^2 violate the triangle "
            f"inequality I1 + I2 >= I3 (by {100 * excess:.3g} %; repair balance_inertia)"
        )


def _check_geometry(where: str, geom: ET.Element | None) -> None:
    if geom is None:
        return
    for shape in geom:
        if shape.tag == "box":
            size = _floats(where, shape, "size", 3, required=True)
            if min(size) <= 0:
                raise RobotModelError(f'{where}: <box size="{shape.get("size")}">: must be > 0')
        elif shape.tag in ("cylinder", "sphere", "capsule"):
            attrs = ("radius",) if shape.tag == "sphere" else ("radius", "length")
            for attr in attrs:
                _scalar(where, shape, attr, required=True, minimum=0.0, strict=True)
        elif shape.tag == "mesh":
            _floats(where, shape, "scale", 3)


def _check_joint(path: Path, joint: ET.Element, links: list[str]) -> JointInfo:
    name, jtype = joint.get("name"), joint.get("type")
    where = f"{path}: joint '{name}'"
    if jtype in ("floating", "planar"):
        raise RobotModelError(f"{where} is {jtype}: fsmc_pin controls fixed-base arms only")
    if jtype not in (*_MOVING, "fixed"):
        raise RobotModelError(
            f"{where}: type {jtype!r} is not one of revolute, continuous, prismatic, fixed"
        )
    for tag in ("parent", "child"):
        el = joint.find(tag)
        link = None if el is None else el.get("link")
        if not link:
            raise RobotModelError(f"{where}: no <{tag} link=...>")
        if link not in links:
            raise RobotModelError(f'{where}: <{tag} link="{link}">: no such link')
    _check_origin(where, joint)
    info = JointInfo(name, jtype)
    axis = joint.find("axis")
    if axis is not None and jtype != "fixed":
        xyz = _floats(where, axis, "xyz", 3, default=[1.0, 0.0, 0.0])
        if math.hypot(*xyz) < 1e-12:
            raise RobotModelError(f'{where}: <axis xyz="{axis.get("xyz")}">: the axis is zero')
    _check_limit(where, joint, info)
    dyn = joint.find("dynamics")
    if dyn is not None:
        info.damping = _scalar(where, dyn, "damping", default=0.0, minimum=0.0)
        info.friction = _scalar(where, dyn, "friction", default=0.0, minimum=0.0)
    mimic = joint.find("mimic")
    if mimic is not None:
        if not mimic.get("joint"):
            raise RobotModelError(f"{where}: <mimic> has no 'joint' attribute")
        info.mimic_multiplier = _floats(where, mimic, "multiplier", 1, default=[1.0])[0]
        info.mimic_offset = _floats(where, mimic, "offset", 1, default=[0.0])[0]
        info.mimic = mimic.get("joint")
    for tag, attrs in (
        ("calibration", ("rising", "falling", "reference_position")),
        ("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position")),
    ):
        el = joint.find(tag)
        for attr in attrs if el is not None else ():
            _floats(where, el, attr, 1)
    return info


def _check_limit(where: str, joint: ET.Element, info: JointInfo) -> None:
    limit = joint.find("limit")
    if limit is None:
        if info.type in ("revolute", "prismatic"):
            raise RobotModelError(
                f"{where}: a {info.type} joint needs <limit lower upper effort velocity>"
            )
        return
    if info.type == "fixed":
        return
    lower = _scalar(where, limit, "lower", default=0.0)
    upper = _scalar(where, limit, "upper", default=0.0)
    missing = [a for a in ("effort", "velocity") if limit.get(a) is None]
    if missing:  # urdfdom refuses the file then
        names = " or ".join(f"'{a}'" for a in missing)
        fixes = ", ".join(f"missing_{a}={'N' if a == 'effort' else 'V'}" for a in missing)
        raise RobotModelError(
            f"{where}: <limit> has no {names} attribute (urdfdom requires them; repair {fixes} "
            "gives every such joint that effort [N m or N] or velocity [rad/s or m/s])"
        )
    for attr in ("effort", "velocity"):
        _scalar(where, limit, attr, required=True, minimum=0.0)
    if info.type == "continuous":
        return
    if lower > upper:
        raise RobotModelError(
            f'{where}: <limit lower="{limit.get("lower")}" upper="{limit.get("upper")}">: '
            "lower > upper"
        )
    info.lower, info.upper = lower, upper


def _link_mass(link: ET.Element) -> float:
    """The ``<mass value>`` [kg] of a link, 0 without ``<inertial>``, NaN if unreadable.

    (An unreadable mass is a fault of its own; NaN keeps it from also being called 0.)
    """
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0
    try:
        return float(inertial.find("mass").get("value"))
    except (AttributeError, TypeError, ValueError):
        return math.nan


def _massless_joints(root: ET.Element, info: UrdfInfo, locked: set) -> list[tuple[str, bool]]:
    """(name, has geometry) of moving joints, neither locked nor ``<mimic>``, that carry no mass.

    "Has geometry": some link they carry has a ``<collision>`` or ``<visual>``,
    which the repair ``inertia_from_geometry`` can take the mass properties of.
    """
    shaped = {
        link.get("name")
        for link in root.findall("link")
        if link.find("collision") is not None or link.find("visual") is not None
    }
    mass = {link.get("name"): _link_mass(link) for link in root.findall("link")}
    below: dict[str, list[str]] = {}
    child_of = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        below.setdefault(parent, []).append(child)
        child_of[joint.get("name")] = child
    out = []
    for name, j in info.joints.items():
        if j.type == "fixed" or j.mimic is not None or name in locked:
            continue
        todo, total, geometry = [child_of[name]], 0.0, False
        while todo:
            link = todo.pop()
            total += mass[link]
            geometry |= link in shaped
            todo += below.get(link, [])
        if total == 0:
            out.append((name, geometry))
    return out


def _check_tree(path: Path, root: ET.Element, links: list[str]) -> int:
    """One root link, every link the child of at most one joint, no loop; returns 0."""
    children: dict[str, list[str]] = {}
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        if child in parent_of:
            raise RobotModelError(
                f"{path}: link '{child}' is the child of two joints "
                f"('{parent_of[child]}' and '{joint.get('name')}')"
            )
        parent_of[child] = joint.get("name")
        children.setdefault(parent, []).append(child)
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        what = ", ".join(f"'{r}'" for r in roots) if roots else "none"
        raise RobotModelError(
            f"{path}: a URDF is one tree with one root link; root links found: {what}"
        )
    seen, todo = set(), [roots[0]]
    while todo:
        link = todo.pop()
        seen.add(link)
        todo += children.get(link, [])
    if len(seen) != len(links):
        lost = sorted(set(links) - seen)
        raise RobotModelError(f"{path}: links {', '.join(lost)} are in a loop of joints")
    return 0

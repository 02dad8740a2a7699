"""Opt-in, reported repairs of URDF files that are physically impossible or incomplete.

A URDF as shipped is used as is or refused (:mod:`.urdf_checks`); the
refusal names the repair that fixes it. A user who accepts the change asks
for it by name (``--repair NAME`` on every command that takes a ROBOT,
``[robot] repair = [...]`` in a scenario, ``load_robot(..., repairs=[...])``),
after MuJoCo's compiler options ``balanceinertia``, ``boundmass``,
``boundinertia`` and ``inertiafromgeom``:

``balance_inertia``
    An inertia that is not positive semi-definite or breaks the triangle
    inequality I1 + I2 >= I3 of its principal moments: negative moments are
    raised to 0, then the two smaller ones are raised by half the excess
    each, so that I1 + I2 = I3 (the smallest change of the sum that makes it
    possible; MuJoCo instead sets all three to their mean). The principal
    axes are kept. A valid inertia is never changed.
``massless_links``
    A link with ``<mass value="0">`` and a non-zero inertia: the inertia is
    zeroed (a body without mass has no rotational inertia).
``bound_mass=KG``
    Every link that moves with a joint gets at least KG [kg] (a link
    without ``<inertial>`` gets a point mass of KG at its origin).
``bound_inertia=KG_M2``
    The principal moments of every moving link with a mass are raised to at
    least KG_M2 [kg m^2].
``missing_effort=N``, ``missing_velocity=V``
    A moving joint whose ``<limit>`` has no ``effort`` (or ``velocity``)
    attribute, which urdfdom requires, gets N [N m or N] (or V [rad/s or
    m/s]): the file is incomplete, not impossible, and only its author or
    the vendor's data sheet knows the true limit.
``bound_effort=N``
    Every moving joint's effort limit below N [N m or N] is raised to N: for
    a file whose limits cannot hold the arm against gravity (a vendor's
    motor torque before the gearbox, written as the joint's), as
    ``fsmc-pin init`` finds it.
``inertia_from_geometry``, ``=density:KG_M3``, ``=mass:KG``
    A moving link without ``<inertial>`` (or with mass 0) gets the mass
    properties of its collision geometry (its visual geometry if it has no
    collision), as a solid of density KG_M3 (default 1000 kg/m^3), or scaled
    to a mass of KG per link. Meshes are read with trimesh
    (:mod:`.mass_properties`).

Links welded to the world (the root and links fixed to it) are left alone:
their mass never enters a fixed-base arm's dynamics. Repairs run in the
order of :data:`REPAIRS` (``missing_effort``, ``missing_velocity``,
``bound_effort``, ``inertia_from_geometry``, ``massless_links``, ``balance_inertia``,
``bound_mass``, ``bound_inertia``), whatever order they are given in; each one that changed
something gives one line (:attr:`Robot.repair_report
<fsmc_pin.model.robot.Robot.repair_report>`), which the command line prints
on stderr and every result records in its metadata.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RobotModelError
from .mass_properties import combine, geometry_solids
from .urdf_checks import inertia_faults, inertia_matrix, welded_links

__all__ = ["REPAIRS", "Repair", "apply_repairs", "parse_repairs"]

#: Repair name -> what its value is ("" when it takes none), in the order they run.
REPAIRS = {
    "missing_effort": "N, the effort limit [N m or N] of a joint whose <limit> has none",
    "missing_velocity": "V, the velocity limit [rad/s or m/s] of a joint whose <limit> has none",
    "bound_effort": "N, the least effort limit [N m or N] of a moving joint",
    "inertia_from_geometry": "density:KG_M3 or mass:KG (optional; density 1000 kg/m^3)",
    "massless_links": "",
    "balance_inertia": "",
    "bound_mass": "KG, the least mass of a moving link",
    "bound_inertia": "KG_M2, the least principal moment of a moving link",
}

_DEFAULT_DENSITY = 1000.0  # kg/m^3: water, the order of plastic and hollow aluminium links


@dataclass(frozen=True)
class Repair:
    """One repair as asked: its name, value and (for inertia_from_geometry) mode."""

    name: str
    value: float | None = None
    mode: str | None = None

    @property
    def spec(self) -> str:
        """As written on the command line: ``bound_mass=0.01``, ``inertia_from_geometry=mass:2``."""
        if self.value is None:
            return self.name
        value = f"{self.value:g}"
        return f"{self.name}={self.mode}:{value}" if self.mode else f"{self.name}={value}"


def parse_repairs(items) -> list[Repair]:
    """The repairs named by ``items`` (``"NAME"`` or ``"NAME=VALUE"``), in their running order.

    Raises
    ------
    RobotModelError
        For an unknown name (listing the known ones), a value missing, given
        to a repair that takes none, not a finite number > 0, or a repair
        given twice.
    """
    if isinstance(items, str):
        items = [items]
    out: dict[str, Repair] = {}
    for item in items:
        name, sep, raw = str(item).partition("=")
        name = name.strip()
        if name not in REPAIRS:
            raise RobotModelError(f"repair {item!r}: unknown; the repairs are {', '.join(REPAIRS)}")
        if name in out:
            raise RobotModelError(f"repair {item!r}: {name} is given twice")
        out[name] = _repair(item, name, raw.strip() if sep else None)
    return [out[n] for n in REPAIRS if n in out]


def _repair(item: str, name: str, raw: str | None) -> Repair:
    if name in ("massless_links", "balance_inertia"):
        if raw is not None:
            raise RobotModelError(f"repair {item!r}: {name} takes no value")
        return Repair(name)
    if raw is None and name != "inertia_from_geometry":
        raise RobotModelError(f"repair {item!r}: give {name}={REPAIRS[name].split(',')[0]}")
    mode = None
    if name == "inertia_from_geometry":
        if raw is None:
            return Repair(name)
        mode, colon, raw = raw.partition(":")
        if not colon or mode not in ("density", "mass"):
            raise RobotModelError(
                f"repair {item!r}: write inertia_from_geometry=density:KG_M3 or =mass:KG"
            )
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise RobotModelError(f"repair {item!r}: {raw!r} is not a finite number > 0")
    return Repair(name, value, mode)


# ---------------------------------------------------------------------------
# Reading and writing <inertial>
# ---------------------------------------------------------------------------


def _inertial(link: ET.Element):
    """(mass [kg], inertia matrix [kg m^2]) of a link's ``<inertial>``, or None.

    None too when the numbers cannot be read: the checks then name the fault.
    """
    el = link.find("inertial")
    if el is None:
        return None
    try:
        mass = float(el.find("mass").get("value"))
        mat = inertia_matrix("", el.find("inertia"))
    except (AttributeError, TypeError, ValueError, RobotModelError):
        return None
    if not (math.isfinite(mass) and np.all(np.isfinite(mat))):
        return None
    return mass, mat


def _write_inertia(link: ET.Element, mat: np.ndarray) -> None:
    el = link.find("inertial").find("inertia")
    for key, (i, j) in zip(
        ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
        ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)),
    ):
        el.set(key, repr(float(mat[i, j])))


def _new_inertial(link: ET.Element, mass: float, com, mat: np.ndarray) -> None:
    """Replace the link's ``<inertial>`` by mass [kg] at ``com`` [m] with ``mat`` [kg m^2]."""
    old = link.find("inertial")
    if old is not None:
        link.remove(old)
    el = ET.SubElement(link, "inertial")
    ET.SubElement(el, "origin", xyz=" ".join(repr(float(c)) for c in com), rpy="0 0 0")
    ET.SubElement(el, "mass", value=repr(float(mass)))
    ET.SubElement(el, "inertia")
    _write_inertia(link, mat)


# ---------------------------------------------------------------------------
# The repairs
# ---------------------------------------------------------------------------


def _balance(mat: np.ndarray) -> np.ndarray:
    """The nearest possible inertia in the sense of the module docstring (axes kept)."""
    eig, axes = np.linalg.eigh(0.5 * (mat + mat.T))
    eig = np.maximum(eig, 0.0)
    excess = eig[2] - eig[0] - eig[1]
    if excess > 0:
        eig[0] += excess / 2
        eig[1] += excess / 2
    return axes @ np.diag(eig) @ axes.T


def _balance_inertia(links, repair, ctx) -> list[str]:
    changed = []
    for link in links:
        got = _inertial(link)
        if got is None or got[0] == 0:
            continue
        if any(inertia_faults(got[1])):
            new = _balance(got[1])
            _write_inertia(link, new)
            rel = np.linalg.norm(new - got[1]) / max(np.linalg.norm(got[1]), 1e-300)
            changed.append(f"{link.get('name')} (changed by {100 * rel:.2g} %)")
    return [f"made the inertia physically possible {_listed(changed)}"] if changed else []


def _massless_links(links, repair, ctx) -> list[str]:
    changed = []
    for link in links:
        got = _inertial(link)
        if got is not None and got[0] == 0 and np.any(got[1] != 0):
            _write_inertia(link, np.zeros((3, 3)))
            changed.append(link.get("name"))
    return [f"zeroed the inertia of massless links, {_listed(changed)}"] if changed else []


def _bound_mass(links, repair, ctx) -> list[str]:
    changed = []
    for link in links:
        got = _inertial(link)
        if got is None and link.find("inertial") is not None:
            continue  # unreadable: the checks name it
        if got is None:
            _new_inertial(link, repair.value, np.zeros(3), np.zeros((3, 3)))
            changed.append(f"{link.get('name')} (no <inertial>)")
        elif got[0] < repair.value:
            link.find("inertial").find("mass").set("value", repr(float(repair.value)))
            changed.append(f"{link.get('name')} (was {got[0]:g} kg)")
    return [f"raised the mass to {repair.value:g} kg {_listed(changed)}"] if changed else []


def _bound_inertia(links, repair, ctx) -> list[str]:
    changed = []
    for link in links:
        got = _inertial(link)
        if got is None or got[0] == 0:  # a massless link keeps a zero inertia
            continue
        eig, axes = np.linalg.eigh(0.5 * (got[1] + got[1].T))
        if eig[0] < repair.value:
            _write_inertia(link, axes @ np.diag(np.maximum(eig, repair.value)) @ axes.T)
            changed.append(f"{link.get('name')} (was {eig[0]:.3g} kg m^2)")
    lines = []
    if changed:
        lines.append(f"raised the principal moments to {repair.value:g} kg m^2 {_listed(changed)}")
    return lines


def _inertia_from_geometry(links, repair, ctx) -> list[str]:
    changed, problems = [], []
    for link in links:
        got = _inertial(link)
        if link.find("inertial") is not None and (got is None or got[0] > 0):
            continue
        solids, trouble = geometry_solids(link, ctx["package_dirs"])
        problems += [f"link '{link.get('name')}': {t}" for t in trouble]
        if not solids:
            continue
        volume = sum(s.volume for s in solids)
        density = repair.value if repair.mode == "density" else _DEFAULT_DENSITY
        if repair.mode == "mass":
            density = repair.value / volume
        mass, com, mat = combine(solids, density)
        _new_inertial(link, mass, com, mat)
        hull = " (convex hull)" if any("convex hull" in s.source for s in solids) else ""
        changed.append(f"{link.get('name')} ({mass:.3g} kg{hull})")
    lines = []
    if changed:
        how = f"{repair.value:g} kg each" if repair.mode == "mass" else f"{density:g} kg/m^3"
        lines.append(f"mass properties from the geometry at {how} {_listed(changed)}")
    if problems:
        lines.append("could not use " + "; ".join(problems))
        ctx["trouble"].append(f"{repair.spec}: {lines[-1]}")
    return lines


def _moving_limits(root):
    """``(joint, <limit>)`` of every joint that moves and has a ``<limit>``."""
    for joint in root.findall("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "continuous", "prismatic") and limit is not None:
            yield joint, limit


def _missing_limit(attr: str):
    def apply(links, repair, ctx) -> list[str]:
        changed = []
        for joint, limit in _moving_limits(ctx["root"]):
            if limit.get(attr) is None:
                limit.set(attr, repr(float(repair.value)))
                changed.append(joint.get("name"))
        if not changed:
            return []
        return [f"set the {attr} limit to {repair.value:g} {_listed(changed, noun='joint')}"]

    return apply


def _bound_effort(links, repair, ctx) -> list[str]:
    changed = []
    for joint, limit in _moving_limits(ctx["root"]):
        try:
            effort = float(limit.get("effort"))
        except (TypeError, ValueError):
            continue  # none (missing_effort) or unreadable: the loader names it
        if effort < repair.value:
            limit.set("effort", repr(float(repair.value)))
            changed.append(f"{joint.get('name')} (was {effort:g})")
    if not changed:
        return []
    return [f"raised the effort limit to {repair.value:g} {_listed(changed, noun='joint')}"]


_APPLY = {
    "missing_effort": _missing_limit("effort"),
    "missing_velocity": _missing_limit("velocity"),
    "bound_effort": _bound_effort,
    "inertia_from_geometry": _inertia_from_geometry,
    "massless_links": _massless_links,
    "balance_inertia": _balance_inertia,
    "bound_mass": _bound_mass,
    "bound_inertia": _bound_inertia,
}


def _listed(items: list[str], most: int = 8, noun: str = "link") -> str:
    """``"on 2 links: a, b"``, the first ``most`` items named."""
    head = ", ".join(items[:most])
    more = f" and {len(items) - most} more" if len(items) > most else ""
    return f"on {len(items)} {noun}{'s' if len(items) != 1 else ''}: {head}{more}"


def apply_repairs(
    root: ET.Element, repairs, path: Path, package_dirs
) -> tuple[list[str], list[str]]:
    """Apply ``repairs`` (from :func:`parse_repairs`) to the parsed URDF ``root``, in place.

    Returns
    -------
    report : list of str
        One line per repair that changed something (or could not use
        something): ``"FILE: repair NAME: what it did to which links"``.
    trouble : list of str
        ``"NAME: could not use ..."`` for each repair that could not do all
        its work (a mesh not found), for the refusal that may follow.
    """
    welded = welded_links(root)
    moving = [link for link in root.findall("link") if link.get("name") not in welded]
    ctx = {"package_dirs": list(package_dirs), "root": root, "trouble": []}
    lines = []
    for repair in repairs:
        for text in _APPLY[repair.name](moving, repair, ctx):
            lines.append(f"{path}: repair {repair.spec}: {text}")
    return lines, ctx["trouble"]

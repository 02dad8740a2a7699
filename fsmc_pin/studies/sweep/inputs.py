"""What a sweep reads, checked and fingerprinted before its folder is touched.

:func:`check_buildable` builds every piece a sample needs (the nominal
robot, each controller, the reference, the simulation options, one
perturbed plant) once, so that a bad gain, a bad reference or a bad
perturbation is refused before the manifest is written.
:func:`input_fingerprints` hashes every input a sample depends on besides
the command line: the URDF file, the mesh files it references, the resolved
robot model, and every controller (:func:`controller_fingerprint`): for a
plugin (by path, ``module:Class`` or entry point) the files it was loaded
from and its distribution's version, for a built-in the code of its modules
(:func:`builtin_fingerprint`). The sweep's parameters carry them
(``params["inputs"]``), so an edited input is refused on resume like a
changed command, naming what changed.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ... import errors
from ...control.registry import ENTRY_POINT_GROUP, ControllerInfo, resolve_controller
from ...errors import FsmcError, ScenarioError
from ...sim.recording import check_run_memory
from ...sim.trajectories import check_limits

__all__ = [
    "check_buildable",
    "builtin_fingerprint",
    "code_digest",
    "controller_changes",
    "controller_fingerprint",
    "input_fingerprints",
    "mesh_files",
    "robot_fingerprint",
]


def check_buildable(sc, labels: Sequence[str], duration: float | None, perturb: Mapping, seed: int):
    """Build once everything a sample of the sweep builds; returns the nominal robot.

    Parameters
    ----------
    sc : Scenario
        The loaded scenario (with any extra controllers added).
    labels : sequence of str
        The controllers the sweep runs.
    duration : float or None
        Simulated time per run [s] (None: the scenario's).
    perturb : mapping
        Fractions of :meth:`~fsmc_pin.model.robot.Robot.perturbed`.
    seed : int
        A plant seed to draw one perturbed plant with.

    Raises
    ------
    ScenarioError or InputError
        Naming the scenario and the controller or key at fault.
    """
    nominal = sc.nominal_robot()
    try:
        options = sc.simulate_options(nominal.nv)
        n_steps = round((duration or sc.duration) / float(sc.simulation["dt"]))
        for label in labels:
            controller = sc.make_controller(label, nominal)  # a bad gain fails here, named
            # A run that cannot fit is refused now, before the (long) limit check.
            check_run_memory(controller, n_steps, options["record_every"], nominal.nv)
        reference = sc.make_reference(nominal, duration=duration or sc.duration)
        check_limits(reference, nominal, duration or sc.duration, dt=float(sc.simulation["dt"]))
        nominal.perturbed(**dict(perturb), seed=int(seed))
    except ScenarioError:
        raise
    except FsmcError as exc:
        raise ScenarioError(f"{sc.source}: {exc}") from None
    return nominal


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _resolve_mesh(uri: str, urdf: Path, package_dirs: Sequence[str]) -> Path | None:
    """The file a mesh ``filename`` of ``urdf`` names (None: not found)."""
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for base in package_dirs:
            cand = Path(base) / rest
            if cand.is_file():
                return cand
        pkg, _, sub = rest.partition("/")
        for base in package_dirs:  # a package folder given itself
            cand = Path(base) / sub
            if Path(base).name == pkg and cand.is_file():
                return cand
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    cand = Path(uri) if os.path.isabs(uri) else urdf.parent / uri
    return cand if cand.is_file() else None


def mesh_files(urdf: Path, package_dirs: Sequence[str]) -> list[tuple[str, Path | None]]:
    """The mesh URIs ``urdf`` references, each with the file it resolves to (or None)."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError):
        return []  # the robot loaded, so this does not happen; nothing to add
    uris = sorted({m.get("filename") for m in root.iter("mesh") if m.get("filename")})
    return [(uri, _resolve_mesh(uri, Path(urdf), package_dirs)) for uri in uris]


def _round(values) -> list:
    """Floats to 12 significant digits, so that the last bits of a parse do not count."""
    return [float(f"{x:.12g}") for x in np.asarray(values, dtype=float).ravel()]


def robot_fingerprint(robot) -> str:
    """SHA-256 of what the simulation uses of ``robot``: every body, joint, limit, friction."""
    model = robot.model
    parts = {
        "joints": [
            [name, j.shortname(), _round(model.jointPlacements[k].homogeneous)]
            for k, (name, j) in enumerate(zip(model.names, model.joints))
        ],
        "inertias": [
            [_round([I.mass]), _round(I.lever), _round(I.inertia)] for I in model.inertias
        ],
        "limits": [
            _round(model.lowerPositionLimit),
            _round(model.upperPositionLimit),
            _round(model.velocityLimit),
            _round(model.effortLimit),
        ],
        "friction": [
            _round(robot.viscous),
            _round(robot.coulomb),
            _round([robot.coulomb_velocity_scale]),
        ],
        "gravity": _round(model.gravity.linear),
        "locked": {k: None if v is None else float(v) for k, v in robot.locked_joints.items()},
    }
    if getattr(robot, "repairs", None):  # only when asked, so older sweeps keep their hash
        parts["repairs"] = list(robot.repairs)
    return _sha(repr(parts).encode())


def input_fingerprints(sc, labels: Sequence[str], nominal) -> dict:
    """The fingerprints of the files and the model a sweep's samples depend on (JSON-ready).

    Keys: ``urdf`` (file name and SHA-256), ``meshes`` (count and one SHA-256
    over every referenced mesh's URI and content; a missing mesh counts as
    missing), ``robot`` (:func:`robot_fingerprint`) and ``controller_files``
    (label -> :func:`controller_fingerprint`, for every controller).
    """
    urdf = Path(nominal.urdf_path)
    meshes = hashlib.sha256()
    found = mesh_files(urdf, nominal.package_dirs)
    for uri, path in found:
        meshes.update(uri.encode() + b"\0")
        meshes.update(_sha(path.read_bytes()).encode() if path is not None else b"missing")
    files = {}
    for label in labels:
        entry = sc.controllers[label]
        info = resolve_controller(entry["controller"], base_dir=entry.get("base_dir", sc.base_dir))
        fingerprint = controller_fingerprint(info)
        if fingerprint is not None:
            files[label] = fingerprint
    return {
        "urdf": {"file": urdf.name, "sha256": _sha(urdf.read_bytes())},
        "meshes": {"files": len(found), "sha256": meshes.hexdigest()},
        "robot": {"name": nominal.name, "sha256": robot_fingerprint(nominal)},
        "controller_files": files,
    }


# -- plugin controllers ------------------------------------------------------

#: fsmc_pin's own folder: a controller defined in it is a built-in, not a plugin.
_PACKAGE = Path(errors.__file__).resolve().parent  # the top module's folder, at any depth


def _imported_names(tree: ast.AST, module: str | None, is_package: bool) -> set[str]:
    """Every module name ``tree`` may import, relative imports resolved against ``module``.

    ``from a.b import c`` gives ``a``, ``a.b`` and ``a.b.c`` (``c`` may be a
    submodule): the caller keeps the names that are files of the plugin.
    """
    package = module if is_package else (module or "").rpartition(".")[0]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                names.update(".".join(parts[:k]) for k in range(1, len(parts) + 1))
        elif isinstance(node, ast.ImportFrom):
            base = []
            if node.level:
                up = package.split(".") if package else []
                if node.level > len(up):  # beyond the top-level package: not importable
                    continue
                base = up[: len(up) - node.level + 1]
            base += node.module.split(".") if node.module else []
            names.update(".".join(base[:k]) for k in range(1, len(base) + 1))
            names.update(".".join([*base, a.name]) for a in node.names if a.name != "*")
    names.discard("")
    return names


def _plugin_files(file: Path, module: str | None, siblings: bool) -> tuple[Path, dict]:
    """The root folder of a plugin's code, and its files ``file`` imports (path -> module).

    ``file`` is the module ``module`` (None: a file loaded by path). A module
    of a package (``pkg.mod``) follows its imports within the top-level
    package ``pkg`` (absolute or relative); a single file, with
    ``siblings``, follows ``import helper`` to a ``helper.py`` beside it.
    The imports are read from the files on disk (:mod:`ast`), never from the
    modules already imported, so that an edit is seen in the same process.
    """
    parts = module.split(".") if module else []
    is_package = file.name == "__init__.py"
    depth = len(parts) if is_package else max(len(parts) - 1, 0)
    top = parts[0] if len(parts) > 1 or is_package else None
    root = file.parents[depth] if depth < len(file.parents) else file.parent
    if top is not None and root / top not in file.parents:  # an unusual loader: the file only
        top, root, siblings = None, file.parent, False

    def locate(name: str) -> Path | None:
        names = name.split(".")
        if top is not None and names[0] == top:
            base = root.joinpath(*names)
            candidates = (base / "__init__.py", base.with_name(base.name + ".py"))
        elif top is None and siblings and len(names) == 1:
            candidates = (root / f"{name}.py",)
        else:
            return None
        return next((c for c in candidates if c.is_file()), None)

    return root, _import_closure({file: module}, locate)


@functools.lru_cache(maxsize=256)
def _imports_of(source: bytes, module: str | None, is_package: bool) -> frozenset:
    """:func:`_imported_names` of a module's source, by content (parsing and walking it is
    the cost of a fingerprint, asked again at every sweep's start)."""
    return frozenset(_imported_names(ast.parse(source), module, is_package))


def _import_closure(found: dict, locate) -> dict:
    """``found`` (path -> module name) grown by every file its files import, as ``locate``
    maps an imported name to a file (None: not followed); read from the disk."""
    todo = list(found)
    while todo:
        path = todo.pop()
        try:
            names = (
                _imports_of(path.read_bytes(), found[path], path.name == "__init__.py")
                if path.suffix == ".py"
                else ()
            )
        except (SyntaxError, ValueError, OSError):
            names = ()  # it imported, so it parsed: it changed since, which its hash shows
        for name in sorted(names):
            dep = locate(name)
            if dep is not None and dep not in found:
                found[dep] = name
                todo.append(dep)
    return found


def _distribution(info: ControllerInfo, module: str | None) -> dict:
    """``{"distribution": name, "version": version}`` of an installed plugin, else ``{}``."""
    if info.origin == "entry point":
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            if ep.name == info.name and getattr(ep, "dist", None) is not None:
                return {"distribution": ep.dist.name, "version": ep.dist.version}
    if module is None:  # a file loaded by path belongs to no distribution
        return {}
    top = module.partition(".")[0]
    # Several distributions may share a namespace package: the first by name, always.
    for name in sorted(importlib.metadata.packages_distributions().get(top) or ()):
        try:
            return {"distribution": name, "version": importlib.metadata.version(name)}
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a stale record
            continue
    return {}


def _module_file(name: str) -> Path | None:
    path = getattr(sys.modules.get(name), "__file__", None)
    return Path(os.path.abspath(path)) if path else None


def controller_fingerprint(info: ControllerInfo) -> dict | None:
    """What a plugin controller's numbers depend on besides its parameters (JSON-ready).

    Parameters
    ----------
    info : ControllerInfo
        A resolved spec (:func:`~fsmc_pin.control.registry.resolve_controller`).

    Returns
    -------
    dict or None
        For a built-in (a class defined in fsmc_pin, however named),
        :func:`builtin_fingerprint`; None for a class defined in fsmc_pin
        outside the registry's built-ins. Else ``origin``
        (``"path"``, ``"module"``, ``"entry point"``, ...), ``file`` (the
        name of the file defining the class), ``files`` (each file of the
        plugin it was loaded from, relative to the plugin's folder -> the
        SHA-256 of its bytes on disk: the module or file named by the spec,
        the class's own module, and the files of the same package or folder
        they import), and for a plugin of an installed distribution
        ``distribution`` and ``version``.
    """
    if info.origin == "built-in":
        return builtin_fingerprint(info.cls)
    # Where it was loaded from (the file, or the module the spec names), then
    # the class's own module when the class was imported into it from elsewhere.
    cls_file = _module_file(info.cls.__module__)
    if info.origin == "path":
        module, starts = None, [(Path(info.source), None)]
    else:
        module = info.cls.__module__
        if info.origin in ("module", "entry point"):
            module = info.source.partition(":")[0].partition(" ")[0]
        starts = [(_module_file(module), module)]
    if cls_file is not None and all(cls_file != f for f, _ in starts):
        starts.append((cls_file, info.cls.__module__))
    starts = [(f, n) for f, n in starts if f is not None]
    if not starts or all(f.resolve().is_relative_to(_PACKAGE) for f, _ in starts):
        return builtin_fingerprint(info.cls)  # fsmc_pin's own class, by a module spec
    dist = _distribution(info, module)
    files = {}
    for start, name in starts:
        root, found = _plugin_files(start, name, siblings=not dist)
        for path in found:
            key = path.relative_to(root).as_posix()
            if key in files and files[key][0] != path:  # two roots with the same layout
                key = f"{root.name}/{key}"
            try:
                digest = _sha(path.read_bytes())
            except OSError:  # removed since it was imported: that is a change too
                digest = "missing"
            files.setdefault(key, (path, digest))
    shown = cls_file or starts[0][0]
    return {
        "origin": info.origin,
        "file": shown.name,
        "files": {k: files[k][1] for k in sorted(files)},
        **dist,
    }


#: The folder whose modules a built-in controller's numbers depend on.
_CONTROL = _PACKAGE / "control"


def code_digest(path: Path) -> str:
    """SHA-256 of a module's code: its syntax tree without docstrings (comments, layout and
    documentation edits leave it unchanged; any change of what runs does not)."""
    try:
        return _code_digest_of(path.read_bytes())
    except (SyntaxError, ValueError, OSError):
        return "unreadable"


@functools.lru_cache(maxsize=256)
def _code_digest_of(source: bytes) -> str:
    # By content: a sweep's start asks for the same few files once per controller (a
    # compare, once per block too), and parsing and dumping them is the cost.
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return _sha(ast.dump(tree).encode())


def _law_modules(cls) -> list[str]:
    """The modules of the laws ``cls`` and its bases name (a ``lazy_law``'s, unimported)."""
    out = []
    for klass in cls.__mro__:
        law = vars(klass).get("law")
        path = getattr(law, "path", None)  # a lazy_law: "module:name"
        if isinstance(path, str):
            out.append(path.partition(":")[0])
        elif law is not None:
            fn = getattr(law, "fn", law)
            out.append(getattr(fn, "__module__", None) or "")
    return [m for m in out if m]


def builtin_fingerprint(cls) -> dict | None:
    """What a built-in controller's numbers depend on besides its parameters (JSON-ready).

    ``origin`` ``"built-in"``, ``file`` (the class's module) and ``files``:
    the code digest (:func:`code_digest`) of the class's module and of each
    module of ``fsmc_pin/control/`` it imports, directly or not (its law,
    the fuzzy tables, the kernel protocol; not the gain rule, whose values
    are parameters), by file name. A law whose code changes between releases (as
    tdc's did when it began to read the applied torque) is then refused on
    resume instead of mixing its samples with the old law's. None for a class
    whose module is not in that folder.
    """
    file = _module_file(cls.__module__)
    if file is None or not file.resolve().is_relative_to(_CONTROL):
        return None
    package = cls.__module__.rpartition(".")[0]  # fsmc_pin.control, however installed

    def locate(name: str) -> Path | None:  # a module of it, not its __init__ (imports them all)
        head, _, leaf = name.rpartition(".")
        path = _CONTROL / f"{leaf}.py"
        return path.resolve() if head == package and path.is_file() else None

    found = {file.resolve(): cls.__module__}
    for module in _law_modules(cls):  # a lazy law's module is imported by name, not by code
        path = locate(module)
        if path is not None:
            found.setdefault(path, module)
    found = _import_closure(found, locate)
    # The gain rule changes no law: what it gives is in the sweep's parameters already.
    files = {path.name: code_digest(path) for path in found if path.name != "gain_rule.py"}
    return {"origin": "built-in", "file": file.name, "files": dict(sorted(files.items()))}


def controller_changes(label: str, old, new) -> list[str]:
    """What changed between two :func:`controller_fingerprint` of ``label``, one phrase each.

    For the refusal of a resumed sweep whose plugin was edited or upgraded.
    ``None`` stands for no plugin (a built-in); a fingerprint made by an
    older fsmc-pin was ``{file, sha256}``.
    """
    old, new = old or {}, new or {}
    if old == new:
        return []
    name = new.get("file") or old.get("file") or "?"
    if not old and new.get("origin") == "built-in":
        return [
            f"controller '{label}' ({name}) was run by an older fsmc-pin, which did not "
            "fingerprint its built-in controllers"
        ]
    if not old or not new:
        now = "is" if new else "is no longer"
        return [f"controller '{label}' {now} a plugin ({name})"]
    if "files" not in old:
        return [f"controller '{label}' ({name}) was fingerprinted by an older fsmc-pin"]
    if old.get("origin") != new.get("origin"):
        origins = f"{old.get('origin')} in DIR, {new.get('origin')} now"
        return [f"the origin of controller '{label}' ({name}) changed ({origins})"]
    out = []
    fa, fb = old.get("files") or {}, new.get("files") or {}
    changed = sorted(k for k in set(fa) | set(fb) if fa.get(k) != fb.get(k))
    if changed:
        shown = ", ".join(Path(k).name if len(changed) == 1 else k for k in changed)
        files = "file" if len(changed) == 1 else "files"
        out.append(f"the {files} of controller '{label}' ({shown}) changed")
    da, db = old.get("distribution"), new.get("distribution")
    if (da, old.get("version")) != (db, new.get("version")):
        dist = db or da
        versions = f"{old.get('version') or 'none'} in DIR, {new.get('version') or 'none'} now"
        out.append(
            f"the version of controller '{label}' (distribution {dist}) changed ({versions})"
        )
    return out or [f"the fingerprint of controller '{label}' ({name}) changed"]

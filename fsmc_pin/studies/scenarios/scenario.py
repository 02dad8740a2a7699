"""A scenario: its checked tables (:class:`Scenario`), and :func:`load_scenario`.

The schema and the file layout are described in :mod:`fsmc_pin.studies.scenarios`."""

from __future__ import annotations

import inspect
import os
import sys
from pathlib import Path

from ... import limits
from ...control.registry import make_controller, resolve_controller
from ...errors import ControllerError, FsmcError, ScenarioError
from ...model.robot import load_robot
from ...sim import trajectories as tr
from ...sim.conditions import IDEAL, load_conditions
from ...sim.disturbances import as_disturbance
from ...sim.simulate import simulate
from .bundled import bundled_scenario_text, bundled_scenarios
from .cartesian import cartesian_reference, check_cartesian
from .checks import check_bound, check_rule, check_type, is_number
from .events import TORQUE_EVENTS, scenario_events, torque_event

# The schema (keys, types, rules, bounds) is in .schema; docs/make_reference.py reads
# it through these names.
from .schema import BOUNDS as _BOUNDS
from .schema import DISTURBANCE as _DISTURBANCE
from .schema import EVENTS as _EVENTS
from .schema import MOVED_KEYS as _MOVED_KEYS
from .schema import OPTIONAL_TABLES as _OPTIONAL_TABLES
from .schema import REFERENCE as _REFERENCE
from .schema import TABLES as _TABLES
from .schema import TOP as _TOP

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["Scenario", "load_scenario", "controller_label"]


def _check_table(table, schema: dict, prefix: str, where: str, skip=()) -> dict:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: '{prefix.rstrip('.')}' must be a table")
    out = {}
    for key in table:
        if key not in schema and key not in skip:
            raise ScenarioError(
                f"{where}: unknown key '{prefix}{key}' (known: {', '.join(sorted(schema))})"
            )
    for key, (kind, required, *rule) in schema.items():
        if key not in table:
            if required:
                raise ScenarioError(f"{where}: missing key '{prefix}{key}'")
            continue
        out[key] = check_type(table[key], kind, prefix + key, where)
        if rule:
            check_rule(out[key], rule[0], prefix + key, where)
        if prefix + key in _BOUNDS:
            check_bound(out[key], _BOUNDS[prefix + key], prefix + key, where)
    return out


def _resolved(spec: str, base_dir, where: str, key: str | None = None):
    try:
        return resolve_controller(spec, base_dir=base_dir)
    except ControllerError as exc:
        at = f"'{key}': " if key else ""
        raise ScenarioError(f"{where}: {at}{exc}") from None


def _check_controller(label: str, table, where: str, base_dir) -> dict:
    prefix = f"controllers.{label}."
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: 'controllers.{label}' must be a table")
    table = dict(table)
    name = table.pop("controller", label)
    if not isinstance(name, str):
        raise ScenarioError(f"{where}: key '{prefix}controller' must be a string")
    key = f"{prefix}controller" if "controller" in table else f"controllers.{label}"
    # Resolved now, so that a bad spec or plugin fails before any work starts.
    info = _resolved(name, base_dir, where, key)
    if "dt" in table:
        raise ScenarioError(
            f"{where}: key '{prefix}dt' is not allowed: controllers run at simulation.dt"
        )
    params = {}
    for key, value in table.items():
        if isinstance(value, (bool, str)):
            params[key] = value
        elif is_number(value) or isinstance(value, list):
            params[key] = check_type(value, "floats", prefix + key, where)
            bound = ("MAX_CONTROLLER_PARAMETER", "magnitude", "")
            check_bound(params[key], bound, prefix + key, where)
        else:
            raise ScenarioError(
                f"{where}: key '{prefix}{key}' must be a number, a list of numbers, "
                f"a string or a boolean, got {value!r}"
            )
    if info.cls is not None:
        _check_params_against(info.cls, name, params, prefix, where)
    return {"controller": name, "params": params}


def _takes(param: inspect.Parameter, kind: type) -> bool:
    """Whether ``param`` declares ``kind`` (bool or str) by its default or its annotation."""
    ann = param.annotation
    text = ann if isinstance(ann, str) else getattr(ann, "__name__", str(ann))
    return type(param.default) is kind or (ann is not param.empty and kind.__name__ in text)


def _check_params_against(cls, name: str, params: dict, prefix: str, where: str) -> None:
    """Unknown keys, and a boolean or a string where the constructor expects a number.

    A boolean (``kp = true``) or a string is accepted only for a parameter
    whose default or annotation says ``bool`` or ``str``; else it would
    silently become a number (true is 1).
    """
    sig = inspect.signature(cls.__init__)
    takes_kwargs = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    accepted = {k: p for k, p in sig.parameters.items() if k not in ("self", "robot", "dt")}
    for key, value in params.items():
        param = accepted.get(key)
        if param is None:
            if takes_kwargs:
                continue
            raise ScenarioError(
                f"{where}: unknown key '{prefix}{key}' for controller '{name}' "
                f"(its parameters: {', '.join(accepted)})"
            )
        for kind, what in ((bool, "true or false"), (str, "a string")):
            if isinstance(value, kind) and not _takes(param, kind):
                raise ScenarioError(
                    f"{where}: key '{prefix}{key}' must be a number or a list of numbers, "
                    f"got {what} ({value!r})"
                )


class Scenario:
    """A validated scenario. Build the pieces with the methods; run with :meth:`run`.

    Attributes
    ----------
    name, description : str
    duration : float
        Simulated time [s].
    robot, perturbation, disturbance, reference, initial, simulation, sensing, actuation : dict
        The validated tables ("seed" / "joints" values already mapped to
        None for "none" / "all"); the older keys ``simulation.noise_*`` and
        ``simulation.saturate`` are moved into ``sensing`` and ``actuation``.
    conditions : str or None
        The conditions named at the top level (``conditions = "lab"``), or
        by :meth:`set_conditions`; None: ``ideal``.
    controllers : dict
        label -> {"controller": the spec (name, module:Class or file.py:Class), "params": {...}}.
    source : str
        The file it was read from (or the bundled name).
    """

    def __init__(self, data: dict, source: str, base_dir: Path | None = None):
        self.source = source
        self.base_dir = base_dir
        where = source
        top = {k: v for k, v in data.items() if k in _TOP}
        sections = set(_TABLES) | {"disturbance", "reference", "controllers", "events"}
        for key in data:
            if key not in _TOP and key not in sections:
                raise ScenarioError(
                    f"{where}: unknown key '{key}' (known: "
                    + ", ".join(sorted(set(_TOP) | sections))
                    + ")"
                )
        for key in sections:
            if key not in data and key not in _OPTIONAL_TABLES:
                raise ScenarioError(f"{where}: missing table '[{key}]'")
        top = _check_table(top, _TOP, "", where)
        self.name = top["name"]
        self.description = top["description"]
        self.duration = top["duration"]
        if self.duration <= 0:
            raise ScenarioError(f"{where}: key 'duration' must be > 0 [s], got {self.duration}")
        self.robot = _check_table(data["robot"], _TABLES["robot"], "robot.", where)
        self.perturbation = _check_table(
            data["perturbation"], _TABLES["perturbation"], "perturbation.", where
        )
        self.initial = _check_table(data["initial"], _TABLES["initial"], "initial.", where)
        self.simulation = _check_table(
            data["simulation"], _TABLES["simulation"], "simulation.", where
        )
        if self.simulation["dt"] < limits.MIN_DT_S:
            raise ScenarioError(
                f"{where}: key 'simulation.dt' must be at least {limits.MIN_DT_S:g} [s] "
                f"(limits.MIN_DT_S), got {self.simulation['dt']:.4g}"
            )
        if self.simulation["substeps"] < 1:
            raise ScenarioError(f"{where}: key 'simulation.substeps' must be >= 1")
        self.sensing = _check_table(data.get("sensing", {}), _TABLES["sensing"], "sensing.", where)
        self.actuation = _check_table(
            data.get("actuation", {}), _TABLES["actuation"], "actuation.", where
        )
        self._move_older_keys(where)
        self.conditions = top.get("conditions")
        self.make_sensing(), self.make_actuation()  # every value checked at loading
        self.disturbance = self._kinded(data["disturbance"], _DISTURBANCE, "disturbance", where)
        events = data.get("events", [])
        if not isinstance(events, list):
            raise ScenarioError(f"{where}: 'events' must be an array of tables ([[events]])")
        self.events = [
            self._kinded(e, _EVENTS, f"events[{i}]", where) for i, e in enumerate(events)
        ]
        self.reference = self._kinded(data["reference"], _REFERENCE, "reference", where)
        if self.reference["kind"] == "cartesian":
            check_cartesian(self.reference, where)
        ctrls = data["controllers"]
        if not isinstance(ctrls, dict) or not ctrls:
            raise ScenarioError(f"{where}: '[controllers]' must hold at least one controller table")
        self.controllers = {
            label: _check_controller(label, t, where, base_dir) for label, t in ctrls.items()
        }

    def _move_older_keys(self, where: str) -> None:
        """``simulation.noise_*`` and ``simulation.saturate`` read as their [sensing] and
        [actuation] keys; a key given in both places is refused."""
        for old, new in _MOVED_KEYS.items():
            key = old.partition(".")[2]
            if key not in self.simulation:
                continue
            table, name = new.split(".")
            target = getattr(self, table)
            if name in target:
                raise ScenarioError(
                    f"{where}: key '{old}' and key '{new}': give it once, in [{table}] "
                    f"('{old}' is its older place)"
                )
            target[name] = self.simulation.pop(key)

    # -- conditions ----------------------------------------------------------------
    def set_conditions(self, spec) -> None:
        """Run under the conditions ``spec`` (a preset or a .toml file): ``--conditions``.

        The scenario's own [sensing] and [actuation] keys still override the
        conditions' (a relative file path is taken from the working folder).
        """
        try:
            loaded = load_conditions(spec, Path.cwd())
        except FsmcError as exc:
            raise ScenarioError(f"--conditions: {exc}") from None
        self.conditions = str(spec)
        self._conditions_base = Path.cwd()
        self._loaded_conditions = ((self.conditions, str(Path.cwd())), loaded)
        self.make_sensing(), self.make_actuation()

    def load_conditions(self):
        """The :class:`~fsmc_pin.sim.conditions.Conditions` this scenario runs under.

        Read once for a ``conditions`` value and folder (make_sensing and
        make_actuation each ask, at every run), again when either changes.
        """
        base = getattr(self, "_conditions_base", None) or self.base_dir
        key = (self.conditions or IDEAL, str(base))
        cached = self.__dict__.get("_loaded_conditions")
        if cached is None or cached[0] != key:
            try:
                cached = (key, load_conditions(key[0], base))
            except FsmcError as exc:
                raise ScenarioError(f"{self.source}: key 'conditions': {exc}") from None
            self._loaded_conditions = cached
        return cached[1]

    def make_sensing(self):
        """The :class:`~fsmc_pin.sim.sensing.Sensing`: the conditions', then [sensing]'s keys."""
        try:
            return self.load_conditions().make_sensing(self.sensing)
        except FsmcError as exc:
            raise ScenarioError(f"{self.source}: {exc}") from None

    def make_actuation(self):
        """The :class:`~fsmc_pin.sim.actuation.Actuation`: the conditions', then [actuation]'s."""
        try:
            return self.load_conditions().make_actuation(self.actuation)
        except FsmcError as exc:
            raise ScenarioError(f"{self.source}: {exc}") from None

    @staticmethod
    def _kinded(table, kinds: dict, section: str, where: str) -> dict:
        if not isinstance(table, dict):
            raise ScenarioError(f"{where}: '{section}' must be a table")
        if "kind" not in table:
            raise ScenarioError(f"{where}: missing key '{section}.kind'")
        kind = table["kind"]
        if kind not in kinds:
            raise ScenarioError(
                f"{where}: key '{section}.kind' must be one of {', '.join(kinds)}, got {kind!r}"
            )
        out = _check_table(table, kinds[kind], f"{section}.", where, skip=("kind",))
        out["kind"] = kind
        return out

    # -- builders ----------------------------------------------------------------
    def _err(self, exc: FsmcError) -> ScenarioError:
        return ScenarioError(f"{self.source}: {exc}")

    def lock(self, items) -> None:
        """Lock more joints: ``"name"`` or ``"name=position"`` items (``--lock``).

        A joint the scenario already locks takes the new position; the
        robot is checked (names, limits, mimic joints) when it is built.
        """
        items = [str(i) for i in items]
        if not items:
            return
        new = {i.partition("=")[0].strip() for i in items}
        kept = [
            e for e in self.robot["locked_joints"] if str(e).partition("=")[0].strip() not in new
        ]
        self.robot["locked_joints"] = kept + items

    def _relative(self, path: str) -> Path:
        """``path`` (``~`` expanded) taken relative to the scenario file's folder."""
        p = Path(path).expanduser()
        return p if p.is_absolute() or self.base_dir is None else self.base_dir / p

    def repair(self, items) -> None:
        """Add repairs (``--repair``) to ``[robot] repair``; one already listed is replaced."""
        items = [str(i) for i in items]
        new = {i.partition("=")[0].strip() for i in items}
        kept = [e for e in self.robot.get("repair", []) if e.partition("=")[0].strip() not in new]
        self.robot["repair"] = kept + items

    def add_package_dirs(self, dirs) -> None:
        """Folders (``--package-dir``, taken as given) searched first for ``package://`` URIs."""
        dirs = [str(Path(d).expanduser().resolve()) for d in dirs]
        self.robot["package_dirs"] = dirs + list(self.robot.get("package_dirs", []))

    def nominal_robot(self):
        """The nominal model (what model-based controllers know), a new Robot each call."""
        spec = self.robot["spec"]
        if self.base_dir is not None and (spec.endswith((".urdf", ".xml")) or "/" in spec):
            path = Path(spec)
            if not path.is_absolute():
                spec = str(self.base_dir / path)
        dirs = [str(self._relative(d)) for d in self.robot.get("package_dirs", [])]
        try:
            robot = load_robot(
                spec,
                locked_joints=self.robot["locked_joints"],
                coulomb_velocity_scale=self.robot["coulomb_velocity_scale"],
                package_dirs=dirs or None,
                repairs=self.robot.get("repair", []),
            )
        except FsmcError as exc:
            raise self._err(exc) from None
        for key in ("viscous", "coulomb"):
            value = self.robot.get(key)
            if isinstance(value, list) and len(value) != robot.nv:
                raise ScenarioError(
                    f"{self.source}: key 'robot.{key}' has {len(value)} values, "
                    f"robot '{robot.name}' has {robot.nv} joints (give 1 or {robot.nv})"
                )
        if "viscous" in self.robot or "coulomb" in self.robot:
            try:
                robot = robot.with_friction(
                    viscous=self.robot.get("viscous"), coulomb=self.robot.get("coulomb")
                )
            except FsmcError as exc:
                raise ScenarioError(f"{self.source}: [robot]: {exc}") from None
        return robot

    def plant(self, nominal=None):
        """The simulated arm: the nominal model changed by [perturbation]."""
        nominal = nominal if nominal is not None else self.nominal_robot()
        p = self.perturbation
        for key in ("mass", "inertia", "friction"):
            if isinstance(p[key], list) and len(p[key]) != nominal.nv:
                raise ScenarioError(
                    f"{self.source}: key 'perturbation.{key}' has {len(p[key])} values, "
                    f"robot '{nominal.name}' has {nominal.nv} bodies (give 1 or {nominal.nv})"
                )
        try:
            return nominal.perturbed(
                mass=p["mass"], inertia=p["inertia"], friction=p["friction"], seed=p["seed"]
            )
        except FsmcError as exc:
            raise ScenarioError(f"{self.source}: [perturbation]: {exc}") from None

    def make_reference(self, robot=None, *, duration=None):
        """The [reference] table as a reference object (:mod:`fsmc_pin.sim.trajectories`).

        Kind "cartesian" (:mod:`fsmc_pin.sim.cartesian`) is solved by IK on
        ``robot`` (default: the nominal robot) over ``duration`` [s] (default:
        the scenario's) at ``simulation.dt``, from the guess ``[initial] q0``;
        solved once for a robot, duration and tables, then kept.
        """
        r = self.reference
        if r["kind"] == "cartesian":
            robot = robot if robot is not None else self.nominal_robot()
            q0 = self._vector(self.initial["q0"], robot.nv, "initial.q0")
            span = self.duration if duration is None else float(duration)
            cache = self.__dict__.setdefault("_references", {})
            dt = self.simulation["dt"]
            return cartesian_reference(r, robot, span, dt, q0, self.source, cache=cache)
        try:
            if r["kind"] == "paper_two_link":
                return tr.paper_two_link_reference()
            if r["kind"] == "paper_scara":
                return tr.paper_scara_reference()
            if r["kind"] == "multisine":
                return tr.MultiSine(r["offset"], r["terms"])
            return tr.Quintic(r["q_start"], r["q_end"], r["move_time"], r["t_start"])
        except FsmcError as exc:
            raise self._err(exc) from None

    def make_disturbance(self):
        """The torque disturbance: [disturbance] plus the sine, step and random ``[[events]]``.

        A :class:`SineDisturbance` for the paper's tables, a
        :class:`~fsmc_pin.sim.disturbances.SumDisturbance` with events, None
        for none.
        """
        d = self.disturbance
        parts = [] if d["kind"] == "none" else [torque_event(d)]
        parts += [torque_event(e) for e in self.events if e["kind"] in TORQUE_EVENTS]
        return as_disturbance(parts)

    def make_events(self) -> list:
        """The payload changes and external wrenches of ``[[events]]`` (fsmc_pin.sim.events)."""
        return scenario_events(self)

    def add_controller(self, spec: str, *, label: str | None = None, params=None, base_dir=None):
        """Add the controller ``spec`` (any registry spec) with ``params``; returns its label.

        The label defaults to the controller class's ``name``. A relative
        ``file.py`` resolves against ``base_dir`` (default: the working
        directory, as on the command line).

        Raises
        ------
        ScenarioError
            If the spec cannot be resolved, a parameter is unknown, or the
            label is taken.
        """
        table = {"controller": spec, **(params or {})}
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        where = f"{self.source} (+ controller {spec})"
        if label is None:
            try:
                info = resolve_controller(spec, base_dir=base)
            except ControllerError as exc:
                if ":" in spec:  # clearly a module:Class or file.py:Class spec
                    raise ScenarioError(str(exc)) from None
                raise ScenarioError(
                    f"{self.source}: no controller '{spec}' (has: {', '.join(self.controllers)}) "
                    f"and no such controller in the registry (or give 'module:Class' or "
                    f"'file.py:Class')"
                ) from None
            label = controller_label(info.cls)
        if label in self.controllers:
            raise ScenarioError(f"{where}: the scenario already has a controller '{label}'")
        entry = _check_controller(label, table, where, base)
        entry["base_dir"] = base
        self.controllers[label] = entry
        return label

    def make_controller(self, label: str, nominal=None):
        """Build the controller ``label`` on its own nominal Robot, at simulation.dt."""
        if label not in self.controllers:
            raise ScenarioError(
                f"{self.source}: no controller '{label}' (has: {', '.join(self.controllers)})"
            )
        entry = self.controllers[label]
        nominal = nominal if nominal is not None else self.nominal_robot()
        try:
            return make_controller(
                entry["controller"],
                nominal,
                label=label,
                base_dir=entry.get("base_dir", self.base_dir),
                dt=self.simulation["dt"],
                **entry["params"],
            )
        except FsmcError as exc:
            raise ScenarioError(f"{self.source}: controllers.{label}: {exc}") from None

    def simulate_options(self, nv: int) -> dict:
        """The keyword arguments of :func:`~fsmc_pin.sim.simulate.simulate` this scenario sets.

        dt, substeps, sensing, actuation, disturbance, record_every, q0, v0
        and scenario, for a robot with ``nv`` joints; the plant, the
        controller, the reference and the duration are the caller's.
        """
        sim = self.simulation
        return dict(
            dt=sim["dt"],
            substeps=sim["substeps"],
            sensing=self.make_sensing(),
            actuation=self.make_actuation(),
            disturbance=self.make_disturbance(),
            events=self.make_events(),
            record_every=sim.get("record_every", 1),
            q0=self._vector(self.initial["q0"], nv, "initial.q0"),
            v0=self._vector(self.initial["v0"], nv, "initial.v0"),
            scenario=self.name,
        )

    def run(self, label: str, *, duration: float | None = None, **overrides):
        """Simulate controller ``label`` on this scenario; returns a Result.

        ``overrides`` are passed to :func:`~fsmc_pin.sim.simulate.simulate`.
        """
        nominal = self.nominal_robot()
        plant = self.plant(nominal)
        # The controller gets its own fresh nominal model, never the plant.
        controller = self.make_controller(label, self.nominal_robot())
        options = self.simulate_options(plant.nv)
        options["metadata"] = {"scenario_file": self.source, "controller_label": label}
        options.update(overrides)
        reference = self.make_reference(nominal, duration=duration)  # its errors name the file
        try:
            return simulate(
                plant,
                controller,
                reference,
                self.duration if duration is None else duration,
                **options,
            )
        except FsmcError as exc:
            if type(exc).__name__ == "SimulationDiverged":
                raise
            raise self._err(exc) from None

    def _vector(self, value, n: int, key: str):
        if isinstance(value, list):
            if len(value) != n:
                raise ScenarioError(
                    f"{self.source}: key '{key}' has {len(value)} values, the robot has {n} joints"
                )
            return value
        return [value] * n

    def __repr__(self) -> str:
        return f"Scenario({self.name!r}, controllers={list(self.controllers)})"


def controller_label(cls) -> str:
    """The default ``[controllers.LABEL]`` of a controller class: its registry name.

    ``cls.name`` (``Controller.name``, e.g. ``fsmc``, ``terminal_smc``); the
    class name in lower case for a class that keeps the base class's
    placeholder ``"controller"``.
    """
    label = getattr(cls, "name", None) or cls.__name__.lower()
    return cls.__name__.lower() if label == "controller" else str(label)


def load_scenario(spec) -> Scenario:
    """Load a bundled scenario by name, or a scenario TOML file by path.

    Raises
    ------
    ScenarioError
        Naming the file and the key at fault.
    """
    text = os.fspath(spec)
    if text in bundled_scenarios():
        raw = bundled_scenario_text(text)
        source, base = f"{text}.toml", None
    else:
        path = Path(text).expanduser()
        if not path.exists():
            raise ScenarioError(
                f"unknown scenario '{text}': not a file, and not a bundled scenario "
                f"({', '.join(bundled_scenarios())})"
            )
        from ...files import check_regular_file  # before the read: a FIFO would block it

        check_regular_file(path, "scenario", error=ScenarioError)
        try:
            raw = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"{path}: cannot be read ({exc})") from None
        source, base = str(path), path.resolve().parent
    try:
        data = tomllib.loads(raw)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML ({exc})") from None
    return Scenario(data, source, base)

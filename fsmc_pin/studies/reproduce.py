"""Reproduce the paper's Sec. 5 end to end: Table 3, Figures 4-5, a verdict on every claim.

:func:`reproduce` runs both experiments of the paper (the two-link arm with
payload, Sec. 5.1, and the three-link SCARA, Sec. 5.2, as the bundled
scenarios ``paper_two_link`` and ``paper_scara``) with every controller of
the registry, then the runs a verdict needs (the same controllers on the
*unperturbed* plant, for robustness) and the runs of a sensitivity study
over what the paper does not print (payload mass, the SCARA Coulomb
coefficient, the FSMC normalization factors and the s' filter, the control
rate: 10 kHz instead of 1 kHz for FSMC and SMC). Runs are
independent and go to a process pool. Everything lands in one folder:

=======================  ====================================================
``table3.md/.json``      IAE per joint of FSMC and SMC, chattering index and
                         effort beside it (the paper's Table 3, rebuilt)
``context.md/.json``     the same metrics for smc_bl, fuzzy_smc, pd,
                         pd_gravity, ctc
``claims.md/.json``      each claim of the paper, our number, a verdict
``sensitivity.md/.json`` the claims' outcome under each varied assumption
``fig*.png``             Figures 4-5 (two-link), the SCARA figures, kr(t),
                         the IAE bar chart
``*_animation.html``     one self-contained animation per robot (FSMC, SMC)
``runs/*.npz``           every run (:meth:`fsmc_pin.result.Result.load`), so
                         every number can be recomputed
``report.md``            all of the above as one page
``summary.json``         every run's metrics, the assumptions, the timings
=======================  ====================================================

How each claim is made measurable (the thresholds are assumptions too and
are listed with the others, :data:`CLAIM_THRESHOLDS`):

* **smaller IAE**: FSMC's IAE (eq. 32) is below SMC's on every joint.
* **faster response**: the settling time, the time after which ``|e|``
  stays below ``band`` for the rest of the run, is no later for FSMC than
  for SMC on every joint and earlier on at least one.
* **same effort except at the start**: ``int tau^2 dt`` over
  ``[t_start, T]`` differs from SMC's by at most ``effort_tol`` (relative) on
  every joint.
* **no chattering**: the share of FSMC's torque power above 10 Hz
  (:func:`fsmc_pin.metrics.high_frequency_share`) over ``[t_start, T]`` is
  below ``hf_max`` on every joint.
* **robust to the parameter change**: FSMC's IAE (summed over the joints)
  on the perturbed plant is at most ``robust_max`` times the one on the
  nominal plant (same disturbance, same reference).

A claim is made for both robots: it holds if it holds on each. It is
*confirmed* if it holds at the baseline assumptions and under every varied
assumption (one variation at a time, the other robot at its baseline),
*refuted* if it fails at the baseline and under every variation, and
*depends on* the named assumptions whose variation changes the outcome
otherwise.
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import inspect
import math
import multiprocessing
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "reproduce",
    "plan_runs",
    "RunSpec",
    "execute_run",
    "run_metrics",
    "settling_time",
    "evaluate_claims",
    "ROBOTS",
    "MAIN_CONTROLLERS",
    "CONTEXT_CONTROLLERS",
    "CLAIMS",
    "CLAIM_THRESHOLDS",
    "QUICK_DURATION",
    "thresholds",
]

#: key -> (bundled scenario, title used in tables and figures).
ROBOTS = {
    "two_link": ("paper_two_link", "two-link arm with payload (Sec. 5.1)"),
    "scara": ("paper_scara", "three-link SCARA (Sec. 5.2)"),
}
#: The comparison of the paper: proposed adaptive FSMC against conventional SMC.
MAIN_CONTROLLERS = ("fsmc", "smc")
#: Context controllers (second table).
CONTEXT_CONTROLLERS = ("smc_bl", "fuzzy_smc", "pd", "pd_gravity", "ctc")
#: Display names.
LABELS = {
    "fsmc": "FSMC (adaptive)",
    "smc": "SMC",
    "smc_bl": "SMC, boundary layer",
    "fuzzy_smc": "fuzzy SMC (fixed kr)",
    "pd": "PD",
    "pd_gravity": "PD + gravity",
    "ctc": "computed torque",
}

#: The claims of Sec. 5, in order: key -> short statement.
CLAIMS = {
    "iae": "smaller tracking error (IAE) than SMC on both robots",
    "response": "faster response than SMC",
    "effort": "about the same control effort as SMC except at the start",
    "chattering": "no chattering",
    "robust": "robust to the parameter change (15 % / 14 %)",
}

#: The thresholds that turn each claim into a yes/no (assumptions, listed in the report).
CLAIM_THRESHOLDS = {
    "band": 0.05,  # [rad or m] settling band of the response claim
    "t_start": 1.0,  # [s] "the start": effort is compared on [t_start, T]
    "effort_tol": 0.2,  # relative difference of int tau^2 dt still "the same"
    "hf_max": 0.05,  # share of torque power above 10 Hz still "chattering-free"
    "robust_max": 1.2,  # IAE(perturbed) / IAE(nominal plant) still "robust"
}

#: Simulated time of ``--quick`` runs [s] (smoke test; the figures are not the paper's).
QUICK_DURATION = 1.0
#: "The start" of a ``--quick`` run [s] (so that the effort claim is evaluated there too).
QUICK_T_START = 0.25


def thresholds(quick: bool = False) -> dict:
    """:data:`CLAIM_THRESHOLDS`, with ``t_start`` shortened for ``--quick`` runs."""
    th = dict(CLAIM_THRESHOLDS)
    if quick:
        th["t_start"] = QUICK_T_START
    return th


# The FSMC parameters varied in the sensitivity study (0.5x and 2x the value in use).
_NORM_PARAMS = ("s_scale", "ds_scale", "ds_cutoff_hz")
_NORM_FACTORS = (0.5, 2.0)
_PAYLOADS = (0.0, 1.0)  # [kg]; the URDF carries 0.5 kg, the baseline
_URDF_PAYLOAD = 0.5  # [kg] mp inside urdf/two_link_payload.urdf
_COULOMB_ALT = 1.2  # [N m, N] the suspected typo of the printed 12
#: Controller sample time of the sample-rate variant [s] (the scenarios: 1 ms).
#: The paper prints no control rate and most likely simulated in continuous time;
#: 10 kHz shows which verdicts the assumed 1 kHz decides.
FAST_DT = 1e-4
#: Controllers of the sample-rate variant (the paper's comparison).
FAST_CONTROLLERS = ("fsmc", "smc")


def fast_substeps(dt_base: float, substeps_base: int, dt: float = FAST_DT) -> int:
    """RK4 steps per sample at sample time ``dt``: the integration step
    ``dt / substeps`` is no coarser than the baseline's ``dt_base / substeps_base``."""
    return max(1, math.ceil(dt / (dt_base / substeps_base) - 1e-9))


# -- what is run ---------------------------------------------------------------
@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run of the study.

    Attributes
    ----------
    robot : str
        Key of :data:`ROBOTS`.
    label : str
        Controller label of the scenario (its ``[controllers.<label>]`` table).
    variant : str
        ``"baseline"`` or the name of a sensitivity variant (``"mp=1"``...).
    plant : str
        ``"perturbed"`` (the paper's changed plant) or ``"nominal"`` (the
        plant equals the controller's nominal model; for the robustness claim).
    duration : float
        Simulated time [s].
    payload : float or None
        Two-link payload mass [kg]; None keeps the URDF's.
    coulomb : float or None
        Coulomb coefficient of every joint [N m or N]; None keeps the scenario's.
    params : tuple of (name, value)
        Controller parameters overriding the scenario's.
    dt : float or None
        Controller sample time [s]; None keeps the scenario's.
    substeps : int or None
        RK4 steps per sample; None keeps the scenario's.
    signals : bool
        Keep the controller's internal signals (kr, s, ...) in the saved file.
    """

    robot: str
    label: str
    variant: str = "baseline"
    plant: str = "perturbed"
    duration: float = 20.0
    payload: float | None = None
    coulomb: float | None = None
    params: tuple = ()
    dt: float | None = None
    substeps: int | None = None
    signals: bool = False

    @property
    def stem(self) -> str:
        """File name of the saved run (without ``.npz``)."""
        v = self.variant.replace("=", "").replace(" ", "").replace(".", "p")
        return f"{self.robot}_{v}_{self.plant}_{self.label}"


def _fsmc_value(scenario, name: str):
    """The value of an FSMC parameter in use: the scenario's, else the controller default."""
    params = scenario.controllers["fsmc"]["params"]
    if name in params:
        return params[name]
    from ..control import fsmc

    sig = inspect.signature(fsmc.AdaptiveFSMC.__init__).parameters
    if name in sig and sig[name].default is not inspect.Parameter.empty:
        return sig[name].default
    return getattr(fsmc, "DEFAULT_" + name.upper(), None)


def _scaled(value, factor):
    if value is None:
        return None
    if isinstance(value, list):
        return [float(x) * factor for x in value]
    if isinstance(value, (int, float)) and math.isfinite(value):
        return float(value) * factor
    return None


def sensitivity_variants(quick: bool = False) -> list[dict]:
    """The varied assumptions: dicts with name, robots, assumption and run options."""
    from .scenarios import load_scenario

    out = []
    payloads = (1.0,) if quick else _PAYLOADS
    for mp in payloads:
        out.append(
            dict(
                name=f"mp={mp:g}",
                assumption=f"payload mass mp = {_URDF_PAYLOAD:g} kg",
                robots=("two_link",),
                payload=mp,
            )
        )
    out.append(
        dict(
            name=f"Fc={_COULOMB_ALT:g}",
            assumption="SCARA Coulomb coefficient 12 as printed",
            robots=("scara",),
            coulomb=_COULOMB_ALT,
        )
    )
    scen = {k: load_scenario(v[0]) for k, v in ROBOTS.items()}
    out.append(
        dict(
            name=f"dt={FAST_DT * 1e3:g}ms",
            assumption="control rate 1 kHz (zero-order hold)",
            robots=tuple(ROBOTS),
            dt=FAST_DT,
            substeps={
                k: fast_substeps(sc.simulation["dt"], sc.simulation["substeps"])
                for k, sc in scen.items()
            },
            labels=FAST_CONTROLLERS,
        )
    )
    if quick:
        return out
    for name in _NORM_PARAMS:
        for f in _NORM_FACTORS:
            per_robot = {}
            for key, sc in scen.items():
                value = _scaled(_fsmc_value(sc, name), f)
                if value is not None:
                    per_robot[key] = value
            if not per_robot:
                continue  # e.g. ds_cutoff_hz None (no filter): nothing to scale
            out.append(
                dict(
                    name=f"{name}x{f:g}",
                    assumption=f"FSMC {name} (value in use)",
                    robots=tuple(per_robot),
                    fsmc_params=per_robot,
                    param=name,
                )
            )
    return out


def plan_runs(quick: bool = False, duration: float | None = None) -> list[RunSpec]:
    """Every run of the study, longest first (the 10 kHz and SCARA runs are the slow ones)."""
    from .scenarios import load_scenario

    specs = []
    for key, (scen_name, _) in ROBOTS.items():
        sc = load_scenario(scen_name)
        T = duration if duration is not None else (QUICK_DURATION if quick else sc.duration)
        for label in MAIN_CONTROLLERS + CONTEXT_CONTROLLERS:
            specs.append(RunSpec(key, label, duration=T, signals=label in MAIN_CONTROLLERS))
        for label in MAIN_CONTROLLERS:
            specs.append(RunSpec(key, label, plant="nominal", duration=T))
        for var in sensitivity_variants(quick):
            if key not in var["robots"]:
                continue
            labels = var.get("labels", MAIN_CONTROLLERS if "fsmc_params" not in var else ("fsmc",))
            params = ()
            if "fsmc_params" in var:
                params = ((var["param"], var["fsmc_params"][key]),)
            for label in labels:
                # SMC's nominal-plant run is context for the robustness claim (about
                # the FSMC): the baseline one is enough, which saves slow model-based runs.
                plants = ("perturbed", "nominal") if label == "fsmc" else ("perturbed",)
                for plant in plants:
                    specs.append(
                        RunSpec(
                            key,
                            label,
                            variant=var["name"],
                            plant=plant,
                            duration=T,
                            payload=var.get("payload"),
                            coulomb=var.get("coulomb"),
                            params=params,
                            dt=var.get("dt"),
                            substeps=var.get("substeps", {}).get(key),
                        )
                    )

    def cost(s):
        # Relative cost, for the longest-first order: controller calls plus RK4
        # steps (all compiled); model-based controllers also evaluate the
        # nominal M, N, G each call, about as costly as one more RK4 step.
        base = 8 if s.robot == "scara" else 1
        dt = s.dt or 1e-3
        sub = s.substeps or base
        model_based = s.label not in ("fsmc", "fuzzy_smc", "pd")
        return s.duration / dt * (sub + (2 if model_based else 1))

    return sorted(specs, key=cost, reverse=True)


# -- one run -------------------------------------------------------------------
def settling_time(t, e, band: float) -> np.ndarray:
    """Per joint, the time after which ``|e| < band`` holds until the end [s].

    0 if it holds from the start, ``inf`` if it does not hold at the last sample.
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(e, dtype=float)).reshape(t.size, -1)
    out = np.empty(a.shape[1])
    for j in range(a.shape[1]):
        above = np.flatnonzero(a[:, j] >= band)
        if above.size == 0:
            out[j] = t[0]
        elif above[-1] == t.size - 1:
            out[j] = math.inf
        else:
            out[j] = t[above[-1] + 1]
    return out


def run_metrics(result, *, band: float, t_start: float) -> dict:
    """The metrics the tables and claims use, JSON-ready (per joint lists)."""
    from ..sim import metrics

    t = result.t
    m = metrics.summary(result)
    early = t <= t_start + 1e-12
    late = t >= t_start - 1e-12
    if early.sum() >= 2 and late.sum() >= 2:
        m["effort_start"] = metrics.effort(t[early], result.tau[early]).tolist()
        m["effort_late"] = metrics.effort(t[late], result.tau[late]).tolist()
    else:  # a run shorter than t_start: no "after the start"
        m["effort_start"] = m["effort"]
        m["effort_late"] = None
    if late.sum() >= 3:
        # Chattering is judged after the start, like the effort: the initial
        # transient (a torque step) has power at every frequency.
        m["hf_power_share_late"] = metrics.high_frequency_share(t[late], result.tau[late]).tolist()
        m["chattering_index_late"] = metrics.chattering_index(t[late], result.tau[late]).tolist()
    else:
        m["hf_power_share_late"] = m["hf_power_share"]
        m["chattering_index_late"] = m["chattering_index"]
    params = (result.metadata.get("controller") or {}).get("params") or {}
    if "ds" in result.signals and params.get("ds_scale") is not None and late.sum() >= 1:
        # How far Table 1's second input (s' / ds_scale) actually moves.
        scale = np.broadcast_to(np.asarray(params["ds_scale"], float), result.q.shape[1:])
        m["ds_input_max_late"] = (np.abs(result.signals["ds"][late]).max(axis=0) / scale).tolist()
    ts = settling_time(t, result.error, band)
    m["settling_time"] = [None if math.isinf(x) else float(x) for x in ts]
    m["band"] = band
    m["t_start"] = t_start
    return m


def _scenario_for(spec: RunSpec):
    """The bundled scenario changed as ``spec`` says (a private copy)."""
    from .scenarios import load_scenario

    sc = copy.deepcopy(load_scenario(ROBOTS[spec.robot][0]))
    if spec.coulomb is not None:
        sc.robot["coulomb"] = float(spec.coulomb)
    if spec.dt is not None:
        sc.simulation = dict(sc.simulation, dt=float(spec.dt))  # the controller is built at it
    if spec.substeps is not None:
        sc.simulation = dict(sc.simulation, substeps=int(spec.substeps))
    if spec.plant == "nominal":
        sc.perturbation = dict(sc.perturbation, mass=0.0, inertia=0.0, friction=0.0)
    if spec.params:
        entry = sc.controllers[spec.label]
        entry["params"] = dict(entry["params"], **dict(spec.params))
    if spec.payload is not None:
        if spec.robot != "two_link":
            raise InputError(f"payload variant: robot '{spec.robot}' has no payload")
        base = sc.nominal_robot
        extra = float(spec.payload) - _URDF_PAYLOAD

        # The payload is a point mass at the tip of link 2, in the frame of
        # joint2; the nominal model (and so the plant made from it) carries it.
        def nominal_robot():
            return base().with_point_mass("joint2", extra, [1.0, 0.0, 0.0])

        sc.nominal_robot = nominal_robot
    return sc


def _simulate_accepts(name: str) -> bool:
    from ..sim.simulate import simulate

    return name in inspect.signature(simulate).parameters


def execute_run(spec: RunSpec, out_dir, th: dict | None = None) -> dict:
    """Run one spec, save it to ``out_dir/<stem>.npz``, return its metrics.

    A diverged run is recorded (time, joint, message) rather than raised.
    Module-level so that a spawned worker process can import it.
    """
    from ..errors import SimulationDiverged

    th = CLAIM_THRESHOLDS if th is None else th
    t0 = time.perf_counter()
    sc = _scenario_for(spec)
    overrides = {}
    if _simulate_accepts("engine"):
        overrides["engine"] = "auto"
    record = {"spec": _spec_dict(spec), "stem": spec.stem}
    try:
        result = sc.run(spec.label, duration=spec.duration, **overrides)
    except SimulationDiverged as exc:
        record.update(
            diverged={"time": exc.time, "joint": exc.joint, "message": str(exc)},
            metrics=None,
            file=None,
            wall_s=time.perf_counter() - t0,
        )
        return record
    result.metadata["reproduce"] = _spec_dict(spec)
    if not spec.signals:
        result.signals = {}  # keeps the sensitivity runs' files small
    path = Path(out_dir) / f"{spec.stem}.npz"
    result.save(path)
    record.update(
        diverged=None,
        metrics=run_metrics(result, band=th["band"], t_start=th["t_start"]),
        file=path.name,
        joint_names=result.joint_names,
        joint_types=result.metadata.get("joint_types"),
        saturation=result.metadata.get("saturation"),
        sim_wall_s=result.metadata.get("wall_time_s"),
        wall_s=time.perf_counter() - t0,
    )
    return record


def _spec_dict(spec: RunSpec) -> dict:
    return {
        "robot": spec.robot,
        "label": spec.label,
        "variant": spec.variant,
        "plant": spec.plant,
        "duration": spec.duration,
        "payload": spec.payload,
        "coulomb": spec.coulomb,
        "params": {k: v for k, v in spec.params},
        "dt": spec.dt,
        "substeps": spec.substeps,
    }


def _worker_init():
    # Workers report through the parent; keep numba/BLAS to one thread each so
    # two workers do not oversubscribe two cores.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


# -- claims ---------------------------------------------------------------------
def _arr(x):
    return np.array([math.inf if v is None else v for v in x], dtype=float)


def evaluate_claims(fsmc: dict, smc: dict, fsmc_nominal: dict | None, th: dict) -> dict:
    """Per claim, for one robot: ``{"holds": bool or None, "value": str, "numbers": dict}``.

    ``fsmc``/``smc`` are :func:`run_metrics` dicts on the perturbed plant,
    ``fsmc_nominal`` FSMC's on the nominal plant (None: robustness not
    evaluated). ``holds`` is None when the runs needed are missing or diverged.
    """
    out = {}
    if fsmc is None or smc is None:
        for key in CLAIMS:
            out[key] = {"holds": None, "value": "diverged", "numbers": {}}
        return out
    ia, ib = np.array(fsmc["iae"]), np.array(smc["iae"])
    ratio = ia / ib
    out["iae"] = {
        "holds": bool(np.all(ia < ib)),
        "value": "IAE FSMC/SMC = " + ", ".join(f"{r:.2g}" for r in ratio),
        "numbers": {"iae_ratio": ratio.tolist()},
    }
    sa, sb = _arr(fsmc["settling_time"]), _arr(smc["settling_time"])
    faster = bool(np.all(sa <= sb) and np.any(sa < sb))
    out["response"] = {
        "holds": faster,
        "value": f"settling (|e| < {th['band']:g}) FSMC "
        + ", ".join(_fmt_time(x) for x in sa)
        + " s; SMC "
        + ", ".join(_fmt_time(x) for x in sb)
        + " s",
        "numbers": {"settling_fsmc": fsmc["settling_time"], "settling_smc": smc["settling_time"]},
    }
    if fsmc.get("effort_late") is None or smc.get("effort_late") is None:
        out["effort"] = {"holds": None, "value": "run shorter than t_start", "numbers": {}}
    else:
        el = np.array(fsmc["effort_late"]) / np.array(smc["effort_late"])
        es = np.array(fsmc["effort_start"]) / np.array(smc["effort_start"])
        out["effort"] = {
            "holds": bool(np.all(np.abs(el - 1.0) <= th["effort_tol"])),
            "value": f"effort FSMC/SMC after {th['t_start']:g} s = "
            + ", ".join(f"{r:.2f}" for r in el)
            + f"; first {th['t_start']:g} s = "
            + ", ".join(f"{r:.2f}" for r in es),
            "numbers": {"effort_ratio_late": el.tolist(), "effort_ratio_start": es.tolist()},
        }
    hf = np.array(fsmc["hf_power_share_late"])
    ts = f"after {th['t_start']:g} s"
    out["chattering"] = {
        "holds": bool(np.all(hf < th["hf_max"])),
        "value": f"{ts}: share > 10 Hz FSMC "
        + ", ".join(f"{x:.2f}" for x in hf)
        + " (SMC "
        + ", ".join(f"{x:.2f}" for x in smc["hf_power_share_late"])
        + "); TV(tau)/s FSMC "
        + ", ".join(f"{x:.3g}" for x in fsmc["chattering_index_late"])
        + " (SMC "
        + ", ".join(f"{x:.3g}" for x in smc["chattering_index_late"])
        + ")",
        "numbers": {
            "hf_fsmc": fsmc["hf_power_share_late"],
            "hf_smc": smc["hf_power_share_late"],
            "ci_fsmc": fsmc["chattering_index_late"],
            "ci_smc": smc["chattering_index_late"],
        },
    }
    if fsmc_nominal is None:
        out["robust"] = {"holds": None, "value": "nominal-plant run missing", "numbers": {}}
    else:
        r = float(np.sum(fsmc["iae"]) / np.sum(fsmc_nominal["iae"]))
        out["robust"] = {
            "holds": bool(r <= th["robust_max"]),
            "value": f"IAE perturbed / nominal plant: FSMC {r:.3f}",
            "numbers": {"robust_ratio_fsmc": r},
        }
    return out


def compare_boundary_layer(fsmc: dict, bl: dict, th: dict) -> dict | None:
    """FSMC against the textbook fix of SMC's chattering (``smc_bl``), for one robot.

    Not a claim of the paper: the question is whether the FSMC's freedom from
    chattering buys anything over a boundary layer of tuned width
    (docs/tuning.md). Both ``fsmc`` and ``bl`` are :func:`run_metrics` dicts
    (None or without ``iae``: a run diverged). Returns the IAE ratio, the
    chattering after the start (share above 10 Hz, total variation per
    second), the late-effort ratio, whether each is chattering-free by the
    claim's threshold ``hf_max``, and whether the FSMC tracks better on
    every joint (``fsmc_better_iae``).
    """
    if not fsmc or not bl or "iae" not in fsmc or "iae" not in bl:
        return None
    ratio = (np.array(fsmc["iae"]) / np.array(bl["iae"])).tolist()
    out = {
        "iae_ratio": ratio,
        "fsmc_better_iae": bool(all(r < 1 for r in ratio)),
        "hf_fsmc": fsmc["hf_power_share_late"],
        "hf_bl": bl["hf_power_share_late"],
        "ci_fsmc": fsmc["chattering_index_late"],
        "ci_bl": bl["chattering_index_late"],
        "fsmc_chattering_free": bool(all(x < th["hf_max"] for x in fsmc["hf_power_share_late"])),
        "bl_chattering_free": bool(all(x < th["hf_max"] for x in bl["hf_power_share_late"])),
        "effort_ratio_late": None,
    }
    if fsmc.get("effort_late") and bl.get("effort_late"):
        out["effort_ratio_late"] = (
            np.array(fsmc["effort_late"]) / np.array(bl["effort_late"])
        ).tolist()
    return out


def _fmt_time(x) -> str:
    return "never" if x is None or math.isinf(x) else f"{x:.2f}"


# -- the study --------------------------------------------------------------------
@dataclass
class _Progress:
    total: int
    stream: object = field(default_factory=lambda: sys.stderr)
    t0: float = field(default_factory=time.perf_counter)
    done: int = 0

    def say(self, text: str) -> None:
        print(f"[{time.perf_counter() - self.t0:6.1f} s] {text}", file=self.stream, flush=True)

    def step(self, text: str) -> None:
        self.done += 1
        self.say(f"{self.done:3d}/{self.total} {text}")


def _run_all(specs, runs_dir, pool, progress: _Progress, th: dict) -> dict:
    records = {}
    if pool is None:
        for spec in specs:
            rec = execute_run(spec, runs_dir, th)
            records[spec] = rec
            progress.step(_describe(spec, rec))
        return records
    futures = {pool.submit(execute_run, s, str(runs_dir), th): s for s in specs}
    for fut in cf.as_completed(futures):
        spec = futures[fut]
        rec = fut.result()
        records[spec] = rec
        progress.step(_describe(spec, rec))
    return records


def _describe(spec: RunSpec, rec: dict) -> str:
    what = f"{spec.robot} {spec.variant} {spec.plant} {spec.label}"
    if rec["diverged"]:
        return f"{what}: DIVERGED at t = {rec['diverged']['time']} s"
    iae = ", ".join(f"{x:.3g}" for x in rec["metrics"]["iae"])
    return f"{what}: IAE {iae} ({rec['wall_s']:.1f} s)"


def _lookup(records, robot, label, variant="baseline", plant="perturbed"):
    for spec, rec in records.items():
        if (spec.robot, spec.label, spec.variant, spec.plant) == (robot, label, variant, plant):
            return rec
    return None


def _metrics_of(records, *key):
    rec = _lookup(records, *key)
    return None if rec is None else rec["metrics"]


def reproduce(
    out="reproduction",
    *,
    quick: bool = False,
    workers: int = 2,
    doc=None,
    html: bool = True,
    duration: float | None = None,
    stream=None,
) -> dict:
    """Run the whole study and write its tables, figures, runs and report to ``out``.

    Parameters
    ----------
    out : path
        Output folder (created).
    quick : bool
        Smoke run: :data:`QUICK_DURATION` s per run and fewer sensitivity points.
    workers : int
        Processes for the independent runs (1: in this process).
    doc : path, optional
        Also write the report as this Markdown file (``docs/reproduction.md``),
        with its figures copied beside it as ``img/repro_*.png``.
    html : bool
        Write one HTML animation per robot (FSMC and SMC side by side).
    duration : float, optional
        Simulated time of every run [s] (overrides the scenarios' and quick's).
    stream : file, optional
        Progress messages (default: stderr).

    Returns
    -------
    dict
        The summary also written as ``summary.json``.
    """
    from ..io import write_atomic, write_json

    if not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers={workers!r}: must be an integer >= 1")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration={duration!r}: must be > 0 [s]")
    out = Path(out)
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    t_begin = time.perf_counter()
    specs = plan_runs(quick=quick, duration=duration)
    progress = _Progress(total=len(specs), stream=stream or sys.stderr)
    progress.say(f"{len(specs)} runs on {workers} worker(s) -> {out}/")
    pool = None
    if workers > 1:
        # spawn, not fork: forking a process that has loaded numba/pinocchio threads is unsafe.
        ctx = multiprocessing.get_context("spawn")
        pool = cf.ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init)
    try:
        records = _run_all(specs, runs_dir, pool, progress, thresholds(quick))
        t_runs = time.perf_counter() - t_begin
        summary = _summarize(records, quick=quick, workers=workers)
        progress.say("figures" + (" and animations" if html else ""))
        t_fig = time.perf_counter()
        summary["figures"] = _figures(out, records, summary, html=html, pool=pool)
        t_fig = time.perf_counter() - t_fig
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)

    summary["timing"] = {
        "runs_s": t_runs,
        "figures_s": t_fig,
        "run_cpu_s": sum(r["wall_s"] for r in records.values()),
    }
    md = {
        "table3": render_table3(summary),
        "context": render_context(summary),
        "claims": render_claims(summary),
        "sensitivity": render_sensitivity(summary),
        "vs_boundary_layer": render_vs_boundary_layer(summary),
    }
    for name, text in md.items():
        write_atomic(out / f"{name}.md", text)
    write_json(out / "table3.json", _table_json(summary, MAIN_CONTROLLERS))
    write_json(out / "context.json", _table_json(summary, CONTEXT_CONTROLLERS))
    write_json(
        out / "claims.json", {"claims": summary["claims"], "thresholds": summary["thresholds"]}
    )
    write_json(out / "sensitivity.json", {"sensitivity": summary["sensitivity"]})
    write_json(out / "vs_boundary_layer.json", {"vs_boundary_layer": summary["vs_boundary_layer"]})
    summary["timing"]["total_s"] = time.perf_counter() - t_begin
    write_json(out / "summary.json", summary)
    write_atomic(out / "report.md", render_report(summary, fig_dir="", md=md))
    if doc is not None:
        doc = Path(doc)
        img = doc.parent / "img"
        img.mkdir(parents=True, exist_ok=True)
        for f in summary["figures"]["png"]:
            shutil.copyfile(out / f, img / f"repro_{f}")
        write_atomic(doc, render_report(summary, fig_dir="img/repro_", md=md, for_doc=True))
    progress.say(f"done in {summary['timing']['total_s']:.1f} s")
    return summary


def _summarize(records, *, quick: bool, workers: int) -> dict:
    from .._version import __version__
    from .scenarios import load_scenario

    robots = {}
    for key, (scen_name, title) in ROBOTS.items():
        base = _lookup(records, key, "fsmc") or _lookup(records, key, "smc")
        controllers = {}
        for label in MAIN_CONTROLLERS + CONTEXT_CONTROLLERS:
            rec = _lookup(records, key, label)
            controllers[label] = {
                "file": None if rec is None or rec["file"] is None else f"runs/{rec['file']}",
                "diverged": None if rec is None else rec["diverged"],
                **({} if rec is None or rec["metrics"] is None else rec["metrics"]),
            }
        robots[key] = {
            "scenario": scen_name,
            "title": title,
            "joint_names": base.get("joint_names"),
            "joint_types": base.get("joint_types"),
            "controllers": controllers,
        }
    th = thresholds(quick)
    # Per robot and variant: the claims' outcome.
    variants = [{"name": "baseline", "assumption": "the assumptions as listed", "robots": ()}]
    variants += sensitivity_variants(quick)
    sens = []
    for var in variants:
        for key in ROBOTS:
            if var["name"] != "baseline" and key not in var["robots"]:
                continue
            v = var["name"]
            f = _metrics_of(records, key, "fsmc", v)
            # Normalization variants change only the FSMC: SMC's baseline runs apply.
            s_var = v if _lookup(records, key, "smc", v) is not None else "baseline"
            s = _metrics_of(records, key, "smc", s_var)
            fn = _metrics_of(records, key, "fsmc", v, "nominal")
            sn = _metrics_of(records, key, "smc", s_var, "nominal")
            claims = evaluate_claims(f, s, fn, th)
            if sn is not None and s is not None and "numbers" in claims["robust"]:
                r = float(np.sum(s["iae"]) / np.sum(sn["iae"]))
                claims["robust"]["numbers"]["robust_ratio_smc"] = r
                if claims["robust"]["holds"] is not None:
                    claims["robust"]["value"] += f", SMC {r:.3f}"
            sens.append(
                {
                    "variant": v,
                    "assumption": var["assumption"],
                    "robot": key,
                    "iae_fsmc": None if f is None else f["iae"],
                    "iae_smc": None if s is None else s["iae"],
                    "claims": claims,
                }
            )
    claims = {}
    for ckey, statement in CLAIMS.items():
        base = {row["robot"]: row["claims"][ckey] for row in sens if row["variant"] == "baseline"}
        base_h = {k: b["holds"] for k, b in base.items()}

        def overall(h: dict):
            # The claims are made for both robots: a claim holds if it holds on each.
            if any(v is None for v in h.values()):
                return None
            return all(h.values())

        base_all = overall(base_h)
        flips, per_robot_changes = [], []
        for var in variants[1:]:
            rows = [r for r in sens if r["variant"] == var["name"]]
            h = dict(base_h)  # a robot the variant does not touch keeps its baseline outcome
            for row in rows:
                h[row["robot"]] = row["claims"][ckey]["holds"]
                if row["claims"][ckey]["holds"] != base_h[row["robot"]]:
                    short = ROBOTS[row["robot"]][1].split(" (")[0]
                    per_robot_changes.append(f"{var['name']} ({short})")
            o = overall(h)
            if o is not None and base_all is not None and o != base_all:
                flips.append(var)
        if base_all is None:
            verdict = "undetermined (a run diverged or is too short)"
        elif flips:
            names = sorted({v["assumption"] for v in flips})
            verdict = "depends on " + "; ".join(names)
        else:
            verdict = "confirmed" if base_all else "refuted"
        claims[ckey] = {
            "claim": statement,
            "per_robot": {k: {"holds": b["holds"], "value": b["value"]} for k, b in base.items()},
            "verdict": verdict,
            "changes_under": [v["name"] for v in flips],
            "per_robot_changes": per_robot_changes,
        }
    # The scenarios' values in use (after any tuning), for the assumptions list.
    fsmc_values = {}
    for key, (scen_name, _) in ROBOTS.items():
        sc = load_scenario(scen_name)
        fsmc_values[key] = {
            n: _fsmc_value(sc, n) for n in ("s_scale", "ds_scale", "ds_cutoff_hz", "ds_init")
        }
    return {
        "fsmc_pin_version": __version__,
        "quick": quick,
        "workers": workers,
        "robots": robots,
        "claims": claims,
        "vs_boundary_layer": {
            key: compare_boundary_layer(
                robots[key]["controllers"]["fsmc"], robots[key]["controllers"]["smc_bl"], th
            )
            for key in ROBOTS
        },
        "sensitivity": sens,
        "thresholds": dict(th),
        "fsmc_values": fsmc_values,
        "smc_step": _smc_step(),
        "smc_bl_phi": {
            key: load_scenario(ROBOTS[key][0]).controllers["smc_bl"]["params"].get("phi")
            for key in ROBOTS
        },
        "fast_substeps": next(
            (v["substeps"] for v in variants if v["name"] == f"dt={FAST_DT * 1e3:g}ms"), {}
        ),
        "assumptions": assumptions(th),
        "runs": [
            {
                **rec["spec"],
                "file": None if rec["file"] is None else f"runs/{rec['file']}",
                "diverged": rec["diverged"],
                "iae": None if rec["metrics"] is None else rec["metrics"]["iae"],
                "wall_s": rec["wall_s"],
            }
            for rec in records.values()
        ],
    }


def _smc_step() -> dict:
    """Per robot, ``K dt / m_min`` [rad/s]: the velocity change one sample of K sgn(s) makes."""
    from .scenarios import load_scenario
    from .tuning import mass_scale

    out = {}
    for key, (name, _) in ROBOTS.items():
        sc = load_scenario(name)
        k = np.max(np.asarray(sc.controllers["smc"]["params"]["k"], dtype=float))
        out[key] = float(k * sc.simulation["dt"] / mass_scale(sc))
    return out


def _assumption_of(variants, name):
    for v in variants:
        if v["name"] == name:
            return v["assumption"]
    return name


def _table_json(summary, labels) -> dict:
    out = {"metrics": _UNITS, "robots": {}}
    for key, rob in summary["robots"].items():
        out["robots"][key] = {
            "scenario": rob["scenario"],
            "joint_names": rob["joint_names"],
            "controllers": {
                label: {
                    k: rob["controllers"][label].get(k)
                    for k in (
                        "file",
                        "diverged",
                        "iae",
                        "chattering_index",
                        "hf_power_share",
                        "effort",
                        "effort_start",
                        "effort_late",
                        "hf_power_share_late",
                        "chattering_index_late",
                        "settling_time",
                        "max_abs_error",
                        "ds_input_max_late",
                    )
                }
                for label in labels
            },
        }
    return out


_UNITS = {
    "iae": "integral |qd - q| dt, trapezoid rule [rad s] (prismatic joints [m s])",
    "chattering_index": "total variation of the applied torque per second [N m/s] ([N/s])",
    "hf_power_share": "share of the detrended torque's power above 10 Hz [-]",
    "effort": "integral tau^2 dt over the run [N^2 m^2 s]",
    "effort_start": "integral tau^2 dt over [0, t_start]",
    "effort_late": "integral tau^2 dt over [t_start, T]",
    "hf_power_share_late": "hf_power_share over [t_start, T]",
    "chattering_index_late": "chattering_index over [t_start, T]",
    "settling_time": "time after which |e| < band for good [s] (null: never)",
    "ds_input_max_late": "FSMC: max |s'| / ds_scale over [t_start, T] (Table 1's 2nd input)",
}


# -- assumptions -------------------------------------------------------------------
def assumptions(th: dict | None = None) -> list[dict]:
    """Every value the study uses that the paper does not print, with its value."""
    from .scenarios import load_scenario

    two = load_scenario("paper_two_link")
    sca = load_scenario("paper_scara")
    out = []

    def add(what, value, source):
        out.append({"assumption": what, "value": value, "where": source})

    add("simulated time", f"{two.duration:g} s (both robots)", "scenario duration")
    add(
        "initial state",
        f"q(0) = {two.initial['q0']}, q'(0) = {two.initial['v0']} (both)",
        "[initial]",
    )
    add(
        "controller sample time, integration",
        f"dt = {two.simulation['dt'] * 1e3:g} ms zero-order hold; RK4 with "
        f"{two.simulation['substeps']} (two-link) / {sca.simulation['substeps']} (SCARA) "
        "steps per sample",
        "[simulation]",
    )
    add("two-link payload mass", f"mp = {_URDF_PAYLOAD:g} kg at the tip of link 2", "URDF")
    add("SCARA link lengths", "l1 = l2 = 1 m", "URDF")
    add("SCARA Coulomb coefficient", f"{sca.robot.get('coulomb')} as printed", "[robot]")
    add(
        "parameter change",
        f"+{two.perturbation['mass'] * 100:g} % (two-link), "
        f"+{sca.perturbation['mass'] * 100:g} % (SCARA) on every mass, inertia and friction "
        "coefficient, deterministic",
        "[perturbation]",
    )
    add("disturbance", "d = 5 sin 3t on every joint, opposing the torque (eq. 1)", "[disturbance]")
    add("torque limit", "1000 N m (N) per joint, clipped", "URDF <limit effort>")
    add(
        "conventional SMC",
        "textbook SMC on the nominal model, K = k sgn(s), C = kd^-1 kp",
        "errata Sec. 4",
    )
    for key, sc in (("two-link", two), ("SCARA", sca)):
        vals = ", ".join(
            f"{n} = {_fsmc_value(sc, n)}"
            for n in ("s_scale", "ds_scale", "ds_cutoff_hz", "ds_init")
        )
        add(f"FSMC normalization and s' filter ({key})", vals, "[controllers.fsmc]")
    add(
        "context controllers",
        f"fuzzy_smc kr = {two.controllers['fuzzy_smc']['params'].get('kr')} / "
        f"{sca.controllers['fuzzy_smc']['params'].get('kr')} (k / 2)",
        "[controllers.fuzzy_smc]",
    )
    add(
        "boundary-layer width of smc_bl",
        f"phi = {two.controllers['smc_bl']['params'].get('phi')} (two-link) / "
        f"{sca.controllers['smc_bl']['params'].get('phi')} (SCARA) rad/s (m/s): "
        "phi = rho K dt / min eig M, rho from the smc_bl study",
        "[controllers.smc_bl], docs/tuning.md",
    )
    th = CLAIM_THRESHOLDS if th is None else th
    add("response: settling band", f"|e| < {th['band']:g} rad (m) for good", "this study")
    add(
        "effort: 'the start'",
        f"first {th['t_start']:g} s; 'same' = within {th['effort_tol'] * 100:g} % on every joint",
        "this study",
    )
    add(
        "chattering-free",
        f"less than {th['hf_max'] * 100:g} % of the torque power above 10 Hz",
        "this study",
    )
    add(
        "robust",
        f"IAE on the perturbed plant at most {th['robust_max']:g} x the nominal plant's",
        "this study",
    )
    return out


# -- figures -----------------------------------------------------------------------
def _figures(out: Path, records, summary, *, html: bool, pool) -> dict:
    from . import plots

    jobs = []
    for key, (_, title) in ROBOTS.items():
        files = {}
        for label in MAIN_CONTROLLERS:
            rec = _lookup(records, key, label)
            if rec is not None and rec["file"]:
                files[label] = str(out / "runs" / rec["file"])
        if len(files) < len(MAIN_CONTROLLERS):
            continue
        jobs.append((key, title, files))
    png, html_files = [], []
    calls = []
    for key, title, files in jobs:
        calls.append((plots.robot_figures, (key, title, files, str(out))))
        if html:
            calls.append((_html_job, (key, title, files, str(out))))
    if pool is None:
        results = [fn(*a) for fn, a in calls]
        png += plots.iae_bar_chart(summary, str(out))
    else:
        futs = [pool.submit(fn, *a) for fn, a in calls]
        png += plots.iae_bar_chart(summary, str(out))  # meanwhile, in this process
        results = [f.result() for f in futs]
    for kind, names in results:
        (png if kind == "png" else html_files).extend(names)
    return {"png": sorted(png), "html": html_files}


def _html_job(key, title, files, out) -> tuple:
    from .. import viz
    from ..sim.result import load_result

    results = [load_result(files[label]) for label in MAIN_CONTROLLERS]
    name = f"{key}_animation.html"
    viz.write_html(
        results,
        Path(out) / name,
        labels=[LABELS[label] for label in MAIN_CONTROLLERS],
        title=f"{title}: FSMC and SMC",
    )
    return "html", [name]


# -- Markdown ----------------------------------------------------------------------
def _j(values, fmt="{:.4g}") -> str:
    if values is None:
        return "-"
    return " / ".join("never" if v is None else fmt.format(v) for v in values)


def _unit(joint_type) -> str:
    return "m s" if joint_type and "prismatic" in str(joint_type).lower() else "rad s"


def render_table3(summary) -> str:
    lines = [
        "| robot | joint | IAE FSMC | IAE SMC | FSMC / SMC | chattering index FSMC | "
        "chattering index SMC | effort FSMC | effort SMC |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for key, rob in summary["robots"].items():
        f, s = rob["controllers"]["fsmc"], rob["controllers"]["smc"]
        names = rob["joint_names"] or []
        types = rob["joint_types"] or [None] * len(names)
        for j, name in enumerate(names):
            if "iae" not in f or "iae" not in s:
                lines.append(f"| {key} | {name} | diverged | | | | | | |")
                continue
            lines.append(
                f"| {ROBOTS[key][1].split(' (')[0]} | {name} | {f['iae'][j]:.4g} {_unit(types[j])}"
                f" | {s['iae'][j]:.4g} {_unit(types[j])} | {f['iae'][j] / s['iae'][j]:.3g} | "
                f"{f['chattering_index'][j]:.3g} | {s['chattering_index'][j]:.3g} | "
                f"{f['effort'][j]:.4g} | {s['effort'][j]:.4g} |"
            )
    lines.append("")
    lines.append(
        "IAE = int |qd - q| dt (eq. 32); chattering index = total variation of the applied "
        "torque per second [N m/s]; effort = int tau^2 dt [N^2 m^2 s]."
    )
    return "\n".join(lines) + "\n"


def render_context(summary) -> str:
    lines = [
        "| robot | controller | IAE per joint | chattering index [N m/s] | "
        "share > 10 Hz | effort per joint | settling (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, rob in summary["robots"].items():
        for label in MAIN_CONTROLLERS + CONTEXT_CONTROLLERS:
            c = rob["controllers"][label]
            name = ROBOTS[key][1].split(" (")[0]
            if "iae" not in c:
                lines.append(f"| {name} | {LABELS[label]} | diverged | | | | |")
                continue
            lines.append(
                f"| {name} | {LABELS[label]} | {_j(c['iae'])} | "
                f"{_j(c['chattering_index'], '{:.3g}')} | "
                f"{_j(c['hf_power_share'], '{:.2f}')} | {_j(c['effort'])} | "
                f"{_j(c['settling_time'], '{:.2f}')} |"
            )
    lines.append("")
    lines.append(
        f"Per-joint values separated by ' / '. Settling: |e| < {summary['thresholds']['band']:g} "
        "rad (m) from then on; never = still outside the band at the end."
    )
    return "\n".join(lines) + "\n"


def _yn(h) -> str:
    return "n/a" if h is None else ("yes" if h else "no")


def render_claims(summary) -> str:
    lines = [
        "| claim | two-link: our number | holds | SCARA: our number | holds | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for c in summary["claims"].values():
        pr = c["per_robot"]
        cells = []
        for key in ROBOTS:
            p = pr.get(key, {"value": "-", "holds": None})
            cells += [p["value"], _yn(p["holds"])]
        lines.append(f"| {c['claim']} | " + " | ".join(cells) + f" | **{c['verdict']}** |")
    lines.append("")
    for c in summary["claims"].values():
        if c["changes_under"]:
            lines.append(
                f"* {c['claim']}: the verdict changes under " + ", ".join(c["changes_under"])
            )
        elif c["per_robot_changes"]:
            lines.append(
                f"* {c['claim']}: the verdict stands, though one robot's outcome changes under "
                + ", ".join(c["per_robot_changes"])
            )
    return "\n".join(lines) + "\n"


def render_vs_boundary_layer(summary) -> str:
    """The FSMC against the boundary-layer SMC (tuned phi), one row per robot."""
    th = summary["thresholds"]
    lines = [
        "| robot | IAE ratio FSMC : SMC-BL per joint | "
        "share > 10 Hz after the start: FSMC; SMC-BL | "
        "TV(tau)/s after the start: FSMC; SMC-BL | effort FSMC / SMC-BL after the start | "
        "FSMC tracks better | both chattering-free |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, c in summary["vs_boundary_layer"].items():
        name = ROBOTS[key][1].split(" (")[0]
        if c is None:
            lines.append(f"| {name} | diverged | | | | | |")
            continue
        lines.append(
            f"| {name} | {_j(c['iae_ratio'], '{:.2f}')} | {_j(c['hf_fsmc'], '{:.2f}')}; "
            f"{_j(c['hf_bl'], '{:.2f}')} | {_j(c['ci_fsmc'], '{:.3g}')}; "
            f"{_j(c['ci_bl'], '{:.3g}')} | {_j(c['effort_ratio_late'], '{:.2f}')} | "
            f"{_yn(c['fsmc_better_iae'])} | "
            f"{_yn(c['fsmc_chattering_free'] and c['bl_chattering_free'])} |"
        )
    phi = summary.get("smc_bl_phi", {})
    lines.append("")
    lines.append(
        "Not a claim of the paper: is the FSMC's freedom from chattering better than the "
        "textbook fix, SMC with sgn(s) replaced by sat(s / phi)? phi = "
        + ", ".join(f"{v} ({ROBOTS[k][1].split(' (')[0]})" for k, v in phi.items())
        + " rad/s, chosen by its own study blind to the FSMC (docs/tuning.md). "
        f"'After the start': over [{th['t_start']:g} s, T]; chattering-free: share "
        f"< {th['hf_max']:g}."
    )
    return "\n".join(lines) + "\n"


def render_sensitivity(summary) -> str:
    keys = list(CLAIMS)
    lines = [
        "| variant | robot | IAE FSMC | IAE SMC | " + " | ".join(keys) + " |",
        "|---|---|---|---|" + "---|" * len(keys),
    ]
    for row in summary["sensitivity"]:
        cl = row["claims"]
        lines.append(
            f"| {row['variant']} | {ROBOTS[row['robot']][1].split(' (')[0]} | "
            f"{_j(row['iae_fsmc'], '{:.3g}')} | {_j(row['iae_smc'], '{:.3g}')} | "
            + " | ".join(_yn(cl[k]["holds"]) for k in keys)
            + " |"
        )
    lines.append("")
    lines.append(
        "Columns iae .. robust: does the claim hold for that robot under that variant "
        "(definitions above). Variants: mp = payload mass [kg]; Fc = SCARA Coulomb "
        "coefficient; <param>x<f> = the FSMC parameter at f times the value in use; "
        f"dt={FAST_DT * 1e3:g}ms = controller sample time {FAST_DT * 1e3:g} ms (10 kHz) "
        "instead of 1 ms, with "
        + ", ".join(
            f"{n} RK4 step(s) per sample ({ROBOTS[k][1].split(' (')[0]})"
            for k, n in summary.get("fast_substeps", {}).items()
        )
        + ", so that the integration step is no coarser than at 1 kHz; FSMC and SMC only. "
        "Normalization variants rerun only the FSMC (SMC does not use them)."
    )
    return "\n".join(lines) + "\n"


def render_report(summary, *, fig_dir: str, md: dict, for_doc: bool = False) -> str:
    from . import plots

    quick = summary["quick"]
    parts = []
    parts.append("# Reproduction of the paper's Sec. 5\n")
    if for_doc:
        parts.append(
            "Generated by `fsmc-pin reproduce --out reproduction --doc docs/reproduction.md` "
            "(do not edit by hand: rerun the command). The command writes the same tables, "
            "the figures, the JSON files and every run (`runs/*.npz`) to `reproduction/`.\n"
        )
    if quick:
        parts.append(
            f"**Quick smoke run** ({QUICK_DURATION:g} s per run, fewer sensitivity points): "
            "the numbers are not the study's.\n"
        )
    t = summary.get("timing", {})
    parts.append(
        f"fsmc_pin {summary['fsmc_pin_version']}; {len(summary['runs'])} runs on "
        f"{summary['workers']} worker(s); runs {t.get('runs_s', 0):.0f} s, figures "
        f"{t.get('figures_s', 0):.0f} s.\n"
    )
    parts.append("## Table 3 (rebuilt): FSMC vs SMC\n")
    parts.append(md["table3"])
    parts.append("## Context: the other controllers on the same runs\n")
    parts.append(md["context"])
    parts.append("## The paper's claims\n")
    parts.append(_claims_definitions(summary["thresholds"]))
    parts.append(md["claims"])
    parts.append("## FSMC vs boundary-layer SMC\n")
    parts.append(md["vs_boundary_layer"])
    parts.append("## Sensitivity to what the paper does not give\n")
    parts.append(md["sensitivity"])
    parts.append("## Figures\n")
    for name, caption in plots.figure_captions(summary):
        parts.append(f"![{caption}]({fig_dir}{name})\n\n*{caption}*\n")
    if summary["figures"]["html"] and not for_doc:
        parts.append(
            "Animations: " + ", ".join(f"[{h}]({h})" for h in summary["figures"]["html"]) + "\n"
        )
    elif for_doc:
        parts.append(
            "The command also writes one HTML animation per robot (FSMC and SMC side by side), "
            "`reproduction/two_link_animation.html` and `reproduction/scara_animation.html`.\n"
        )
    parts.append("## Assumptions\n")
    parts.append("| assumption | value | where |\n|---|---|---|\n")
    parts.append(
        "".join(
            f"| {a['assumption']} | {a['value']} | {a['where']} |\n" for a in summary["assumptions"]
        )
    )
    parts.append("\n## Discussion\n")
    parts.append(discussion(summary))
    return "\n".join(parts)


def _claims_definitions(th: dict) -> str:
    return (
        "How each claim is measured (thresholds listed under Assumptions):\n\n"
        "* *smaller IAE*: FSMC's IAE below SMC's on every joint.\n"
        f"* *faster response*: settling time (|e| < {th['band']:g} rad or m for the rest of "
        "the run) no later than SMC's on every joint, earlier on one at least.\n"
        f"* *same effort except at the start*: int tau^2 dt over [{th['t_start']:g} s, T] "
        f"within {th['effort_tol'] * 100:g} % of SMC's on every joint.\n"
        f"* *no chattering*: under {th['hf_max'] * 100:g} % of FSMC's torque power above "
        f"10 Hz over [{th['t_start']:g} s, T] on every joint (SMC's share shown for "
        "comparison).\n"
        "* *robust*: FSMC's IAE (sum over joints) on the perturbed plant at most "
        f"{th['robust_max']:g} x its IAE on the nominal plant.\n\n"
        "Verdict: a claim holds if it holds on both robots. *confirmed* if it holds at the "
        "baseline and under every variation of the sensitivity table (one at a time, the "
        "other robot at its baseline); *refuted* if it fails at the baseline and no "
        "variation changes that; otherwise *depends on* the assumptions whose variation "
        "changes the outcome.\n"
    )


def _sens_row(summary, variant: str, robot: str):
    for row in summary["sensitivity"]:
        if row["variant"] == variant and row["robot"] == robot:
            return row
    return None


def _changes(summary, variant: str, robot: str) -> list[str]:
    """Claims whose outcome for ``robot`` differs under ``variant`` from the baseline."""
    base, row = _sens_row(summary, "baseline", robot), _sens_row(summary, variant, robot)
    if base is None or row is None:
        return []
    out = []
    for k in CLAIMS:
        a, b = base["claims"][k]["holds"], row["claims"][k]["holds"]
        if a != b:
            out.append(f"{k} {_yn(a)} -> {_yn(b)}")
    return out


def _dependence(summary) -> list[str]:
    """Bullets: per unprinted assumption, which claims' outcomes move (from the table)."""
    out = []
    fast = f"dt={FAST_DT * 1e3:g}ms"
    names = {k: ROBOTS[k][1].split(" (")[0] for k in ROBOTS}
    # Sample time.
    lines = []
    for key in ROBOTS:
        b, f = _sens_row(summary, "baseline", key), _sens_row(summary, fast, key)
        if b is None or f is None or b["iae_smc"] is None or f["iae_smc"] is None:
            continue
        if b["iae_fsmc"] is None or f["iae_fsmc"] is None:
            continue
        ch = _changes(summary, fast, key)
        step = summary.get("smc_step", {}).get(key)
        step_txt = ""
        if step is not None:
            step_txt = (
                f" At 1 kHz one sample of SMC's K sgn(s) changes the velocity by up to "
                f"K dt / min eig M = {step:.2g} rad/s (m/s), at 10 kHz by a tenth of that."
            )
        lines.append(
            f"  * {names[key]}: IAE SMC {_j(b['iae_smc'], '{:.3g}')} at 1 kHz, "
            f"{_j(f['iae_smc'], '{:.3g}')} at 10 kHz; FSMC {_j(b['iae_fsmc'], '{:.3g}')} and "
            f"{_j(f['iae_fsmc'], '{:.3g}')}. Outcomes that change: "
            + (", ".join(ch) if ch else "none")
            + "."
            + step_txt
        )
    if lines:
        out.append(
            "* **Control rate** (not printed; assumed 1 kHz with zero-order hold; the paper "
            "most likely simulated in continuous time). Rerun at 10 kHz:"
        )
        out += lines
    # Payload, Coulomb, FSMC normalization.
    groups = [
        ("**Payload mass** (not printed; 0.5 kg assumed)", [f"mp={m:g}" for m in _PAYLOADS]),
        ("**SCARA Coulomb coefficient** (12 as printed vs 1.2)", [f"Fc={_COULOMB_ALT:g}"]),
        (
            "**FSMC normalization and s' filter** (not printed; tuning study)",
            [f"{n}x{f:g}" for n in _NORM_PARAMS for f in _NORM_FACTORS],
        ),
    ]
    for title, variants in groups:
        found, moved = [], []
        for v in variants:
            for key in ROBOTS:
                if _sens_row(summary, v, key) is None:
                    continue
                found.append(v)
                ch = _changes(summary, v, key)
                if ch:
                    moved.append(f"{v} on the {names[key]}: " + ", ".join(ch))
        if not found:
            continue
        out.append(
            f"* {title}: "
            + ("; ".join(moved) if moved else "no claim's outcome changes on either robot")
            + "."
        )
    # Boundary layer.
    bl_lines = []
    for key, c in summary.get("vs_boundary_layer", {}).items():
        if c is None:
            continue
        better = "tracks better than" if c["fsmc_better_iae"] else "does not track better than"
        free = (
            "both are chattering-free after the start"
            if c["fsmc_chattering_free"] and c["bl_chattering_free"]
            else (
                "only the FSMC is chattering-free after the start"
                if c["fsmc_chattering_free"]
                else "the FSMC is not chattering-free after the start"
            )
        )
        bl_lines.append(
            f"  * {names[key]}: the FSMC {better} the boundary-layer SMC (IAE ratio "
            f"{_j(c['iae_ratio'], '{:.2f}')}); {free} (share > 10 Hz FSMC "
            f"{_j(c['hf_fsmc'], '{:.2f}')}, SMC-BL {_j(c['hf_bl'], '{:.2f}')})."
        )
    if bl_lines:
        out.append(
            "* **Boundary-layer width phi** (not in the paper; the baseline is ours). It "
            "enters no claim of the paper, only the comparison with the textbook fix: with "
            "the width chosen by its own study (docs/tuning.md; the earlier phi = 0.05 rad/s "
            "was below what a 1 kHz loop can hold and chattered like the plain SMC):"
        )
        out += bl_lines
    return out


def discussion(summary) -> str:
    """Plain statements, drawn from the numbers, of where we agree with the paper and not."""
    cl = summary["claims"]
    rob = summary["robots"]
    out = []
    for key in ROBOTS:
        f, s = rob[key]["controllers"]["fsmc"], rob[key]["controllers"]["smc"]
        if "iae" not in f or "iae" not in s:
            out.append(f"* {ROBOTS[key][1]}: a run diverged, no comparison.")
            continue
        r = np.array(f["iae"]) / np.array(s["iae"])
        name = ROBOTS[key][1]
        if np.all(r < 1):
            out.append(
                f"* {name}: the FSMC tracks better than SMC, as the paper says "
                f"(IAE ratio FSMC/SMC {_j(r.tolist(), '{:.2f}')})."
            )
        elif np.all(r > 1):
            out.append(
                f"* {name}: **this contradicts the paper**: the model-based SMC, which knows "
                "the nominal model, tracks better than the model-free FSMC (IAE ratio "
                f"FSMC/SMC {_j(r.tolist(), '{:.2f}')})."
            )
        else:
            out.append(
                f"* {name}: mixed: FSMC/SMC IAE ratio {_j(r.tolist(), '{:.2f}')} per joint; "
                "the paper's claim holds on some joints only."
            )
        ctc = rob[key]["controllers"].get("ctc", {})
        if "iae" in ctc:
            out.append(
                f"  Computed torque on the same nominal model reaches IAE {_j(ctc['iae'])}, "
                f"FSMC {_j(f['iae'])}, SMC {_j(s['iae'])}."
            )
    for c in cl.values():
        v = c["verdict"]
        if v == "refuted":
            out.append(f"* Claim '{c['claim']}': **refuted** by our runs.")
        elif v.startswith("depends"):
            out.append(
                f"* Claim '{c['claim']}': its outcome changes with an assumption the paper "
                f"does not print ({', '.join(c['changes_under'])}); we cannot confirm it "
                "without the paper's values."
            )
        elif v == "confirmed":
            out.append(f"* Claim '{c['claim']}': confirmed on both robots.")
    for key in ROBOTS:
        c = rob[key]["controllers"]
        f, s, b = c["fsmc"], c["smc"], c.get("smc_bl", {})
        if all(x.get("effort_late") for x in (f, s, b)):
            rs = np.array(f["effort_late"]) / np.array(s["effort_late"])
            rb = np.array(f["effort_late"]) / np.array(b["effort_late"])
            out.append(
                f"* Effort, {ROBOTS[key][1]}: after the start the FSMC spends "
                f"{_j(rs.tolist(), '{:.2f}')} times SMC's int tau^2 dt and "
                f"{_j(rb.tolist(), '{:.2f}')} times the boundary-layer SMC's. SMC's sgn term "
                "switches between +-K at the 1 kHz sample rate (chattering index "
                f"{_j(s['chattering_index_late'], '{:.3g}')} N m/s), and that switching, not "
                "the tracking, dominates its effort."
            )
    out.append("\n### What the verdicts depend on\n")
    out += _dependence(summary)
    out.append(
        "\nWhy the model-free FSMC can lose to SMC here: the FSMC's torque is "
        "`kd s + kr * table(s, s')`; a static load such as gravity (two-link arm, joints "
        "measured from the horizontal) must then be held by a nonzero `s`, i.e. a "
        "persistent tracking error, while the SMC and computed torque cancel the nominal "
        "gravity with their model (the 15 % change leaves most of it cancelled). The SCARA "
        "moves in the horizontal plane (gravity only on the prismatic joint), so this "
        "matters less there. The paper's figures cannot be compared with ours curve by "
        "curve: they did not survive in the text we have, nor did Table 3's numbers."
    )
    for key in ROBOTS:
        f = rob[key]["controllers"]["fsmc"]
        x = f.get("ds_input_max_late")
        if x is not None and max(x) < 0.05:
            out.append(
                f"\n{ROBOTS[key][1]}: with the s' normalization in use, the table's second "
                f"input |s'| / ds_scale stays below {max(x):.2g} after the start: Table 1 is "
                "then used only along its s' = 0 column, i.e. the FSMC acts as a fuzzy "
                "function of s alone, and varying ds_scale or the s' filter by 2x cannot "
                "change the outcome. The claims above hold (or fail) for that controller."
            )
    out.append(
        "\nThe FSMC's chattering and its tracking depend strongly on the normalization of "
        "s and s' and on how s' is estimated, none of which the paper gives: see the "
        "sensitivity table. The values in use are listed under Assumptions."
    )
    return "\n".join(out) + "\n"

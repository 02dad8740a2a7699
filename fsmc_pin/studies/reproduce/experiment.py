"""What the reproduction of Sec. 5 runs: robots, controllers, claims, thresholds, variants.

The constants shared by the study's modules and by nobody else's
(:mod:`fsmc_pin.studies.reproduce.figures` takes what it draws as arguments), the
sensitivity variants (what the paper does not print, varied one at a time)
and :func:`plan_runs`, the list of every closed-loop run as :class:`RunSpec`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..scenarios import load_scenario

__all__ = [
    "ROBOTS",
    "MAIN_CONTROLLERS",
    "CONTEXT_CONTROLLERS",
    "LABELS",
    "CLAIMS",
    "CLAIM_THRESHOLDS",
    "QUICK_DURATION",
    "QUICK_T_START",
    "FAST_DT",
    "FAST_CONTROLLERS",
    "NORM_PARAMS",
    "NORM_FACTORS",
    "PAYLOADS",
    "URDF_PAYLOAD",
    "COULOMB_ALT",
    "thresholds",
    "short_title",
    "fast_substeps",
    "fast_variant_name",
    "RunSpec",
    "fsmc_value",
    "sensitivity_variants",
    "plan_runs",
]

#: key -> (bundled scenario, title used in tables and figures).
ROBOTS = {
    "two_link": ("paper_two_link", "two-link arm with payload (Sec. 5.1)"),
    "scara": ("paper_scara", "three-link SCARA (Sec. 5.2)"),
}
#: The comparison of the paper: proposed adaptive FSMC against conventional SMC.
MAIN_CONTROLLERS = ("fsmc", "smc")


def _context_controllers() -> tuple[str, ...]:
    """The labels both paper scenarios carry besides the main comparison, in file order.

    Read from the scenario files, so that the registry and the scenarios stay
    the only lists of controllers: a controller table added to both paper
    scenarios joins the context table.
    """
    per_robot = [list(load_scenario(name).controllers) for name, _ in ROBOTS.values()]
    first, others = per_robot[0], per_robot[1:]
    return tuple(
        label
        for label in first
        if label not in MAIN_CONTROLLERS and all(label in o for o in others)
    )


#: Context controllers (second table): every other controller of both paper scenarios.
CONTEXT_CONTROLLERS = _context_controllers()
#: Display names (a controller not listed is shown by its label).
LABELS = {
    "fsmc": "FSMC (adaptive)",
    "smc": "SMC",
    "smc_bl": "SMC, boundary layer",
    "fuzzy_smc": "fuzzy SMC (fixed kr)",
    "pd": "PD",
    "pd_gravity": "PD + gravity",
    "ctc": "computed torque",
    "sta": "super-twisting SMC",
    "tdc": "time-delay control",
    "ismc": "integral SMC",
    "fsmc_i": "FSMC, integral surface",
    "slotine_li": "Slotine-Li adaptive",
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

#: The FSMC parameters varied in the sensitivity study, at these factors of the value in use.
NORM_PARAMS = ("s_scale", "ds_scale", "ds_cutoff_hz")
#: Factors [-] applied to each of :data:`NORM_PARAMS`.
NORM_FACTORS = (0.5, 2.0)
#: Two-link payload masses of the sensitivity study [kg]; the URDF carries 0.5 kg, the baseline.
PAYLOADS = (0.0, 1.0)
#: Payload mass mp inside urdf/two_link_payload.urdf [kg].
URDF_PAYLOAD = 0.5
#: SCARA Coulomb coefficient of the variant [N m, N]: the suspected typo of the printed 12.
COULOMB_ALT = 1.2
#: Controller sample time of the sample-rate variant [s] (the scenarios: 1 ms).
#: The paper prints no control rate and most likely simulated in continuous time;
#: 10 kHz shows which verdicts the assumed 1 kHz decides.
FAST_DT = 1e-4
#: Sample time [s] at which the runs the figures do not draw are stored
#: (``runs/*.npz``, 100 Hz, no signals): their metrics come from every
#: simulated sample all the same (:func:`fsmc_pin.sim.recording.thinned`).
STORE_DT = 0.01
#: Controllers of the sample-rate variant (the paper's comparison).
FAST_CONTROLLERS = ("fsmc", "smc")


def thresholds(quick: bool = False) -> dict:
    """:data:`CLAIM_THRESHOLDS`, with ``t_start`` shortened for ``--quick`` runs."""
    th = dict(CLAIM_THRESHOLDS)
    if quick:
        th["t_start"] = QUICK_T_START
    return th


def short_title(key: str) -> str:
    """The title of robot ``key`` without its section reference ("two-link arm with payload")."""
    return ROBOTS[key][1].split(" (")[0]


def fast_substeps(dt_base: float, substeps_base: int, dt: float = FAST_DT) -> int:
    """RK4 steps per sample at sample time ``dt``: the integration step
    ``dt / substeps`` is no coarser than the baseline's ``dt_base / substeps_base``."""
    return max(1, math.ceil(dt / (dt_base / substeps_base) - 1e-9))


def fast_variant_name() -> str:
    """Name of the sample-rate variant (``"dt=0.1ms"``)."""
    return f"dt={FAST_DT * 1e3:g}ms"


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


def fsmc_value(scenario, name: str):
    """The value of an FSMC parameter in use: the built controller's (scenario or default).

    A per-joint array with one value is returned as that number, else as a list.
    """
    value = getattr(scenario.make_controller("fsmc"), name)
    if isinstance(value, np.ndarray):
        return float(value[0]) if np.all(value == value[0]) else value.tolist()
    return value


def _scaled(value, factor):
    """``value`` (a number or a per-joint list) times ``factor``; None if it cannot be scaled."""
    if value is None:
        return None
    if isinstance(value, list):
        return [float(x) * factor for x in value]
    if isinstance(value, (int, float)) and math.isfinite(value):
        return float(value) * factor
    return None


def _normalization_variants(scen: dict) -> list[dict]:
    """The FSMC normalization / s' filter variants: each of :data:`NORM_PARAMS` scaled."""
    out = []
    for name in NORM_PARAMS:
        for f in NORM_FACTORS:
            per_robot = {}
            for key, sc in scen.items():
                value = _scaled(fsmc_value(sc, name), f)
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
    out.append(_active_ds_variant(scen))
    return out


def active_ds_scale(scenario, duration: float | None = None) -> list[float]:
    """ds_scale [rad/s^2 or m/s^2] that makes Table 1's s' input span [-1, 1]: per joint,
    the largest |s'| of the baseline FSMC run after :data:`CLAIM_THRESHOLDS` ``t_start``.

    With the default ds_scale the normalized s' stays below 1e-4 after the
    start, so the table is read along its s' = 0 column only; this is the
    normalization matched to the s' the controller actually sees. Measured
    by one pilot run (the baseline FSMC, perturbed plant; compiled, well
    under a second).
    """
    result = scenario.run("fsmc", duration=duration)
    late = result.t >= CLAIM_THRESHOLDS["t_start"]
    peak = np.abs(result.signals["ds"][late]).max(axis=0)
    return [float(x) if x > 0 else 1.0 for x in peak]


@functools.cache
def _bundled_active_ds_scale(scenario_name: str) -> tuple[float, ...]:
    # Planning the runs and summarizing them both list the variants: one pilot run each.
    return tuple(active_ds_scale(load_scenario(scenario_name)))


def _active_ds_variant(scen: dict) -> dict:
    """The variant in which the s' input is active: ds_scale = the observed range of s'."""
    per_robot = {key: list(_bundled_active_ds_scale(ROBOTS[key][0])) for key in scen}
    return dict(
        name="ds_active",
        assumption="FSMC ds_scale (s' input near 0); here matched to the observed max |s'|",
        robots=tuple(per_robot),
        fsmc_params=per_robot,
        param="ds_scale",
    )


def sensitivity_variants(quick: bool = False) -> list[dict]:
    """The varied assumptions: dicts with name, robots, assumption and run options."""
    out = []
    payloads = (1.0,) if quick else PAYLOADS
    for mp in payloads:
        out.append(
            dict(
                name=f"mp={mp:g}",
                assumption=f"payload mass mp = {URDF_PAYLOAD:g} kg",
                robots=("two_link",),
                payload=mp,
            )
        )
    out.append(
        dict(
            name=f"Fc={COULOMB_ALT:g}",
            assumption="SCARA Coulomb coefficient 12 as printed",
            robots=("scara",),
            coulomb=COULOMB_ALT,
        )
    )
    scen = {k: load_scenario(v[0]) for k, v in ROBOTS.items()}
    out.append(
        dict(
            name=fast_variant_name(),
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
    return out + _normalization_variants(scen)


def _variant_specs(key: str, var: dict, duration: float) -> list[RunSpec]:
    """The runs of sensitivity variant ``var`` on robot ``key``."""
    labels = var.get("labels", MAIN_CONTROLLERS if "fsmc_params" not in var else ("fsmc",))
    params = ()
    if "fsmc_params" in var:
        value = var["fsmc_params"][key]
        # a per-joint list becomes a tuple: a RunSpec is hashable (it keys the records)
        params = ((var["param"], tuple(value) if isinstance(value, list) else value),)
    specs = []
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
                    duration=duration,
                    payload=var.get("payload"),
                    coulomb=var.get("coulomb"),
                    params=params,
                    dt=var.get("dt"),
                    substeps=var.get("substeps", {}).get(key),
                )
            )
    return specs


def _cost(s: RunSpec) -> float:
    """Relative cost of a run, for the longest-first order."""
    # Controller calls plus RK4 steps (all compiled); model-based controllers
    # also evaluate the nominal M, N, G each call, about as costly as one more
    # RK4 step.
    base = 8 if s.robot == "scara" else 1
    dt = s.dt or 1e-3
    sub = s.substeps or base
    model_based = s.label not in ("fsmc", "fuzzy_smc", "pd")
    return s.duration / dt * (sub + (2 if model_based else 1))


def plan_runs(quick: bool = False, duration: float | None = None) -> list[RunSpec]:
    """Every run of the study, longest first (the 10 kHz and SCARA runs are the slow ones).

    Parameters
    ----------
    quick : bool
        :data:`QUICK_DURATION` s per run and fewer sensitivity points.
    duration : float, optional
        Simulated time of every run [s]; overrides the scenarios' and ``quick``'s.
    """
    specs = []
    for key, (scen_name, _) in ROBOTS.items():
        sc = load_scenario(scen_name)
        T = duration if duration is not None else (QUICK_DURATION if quick else sc.duration)
        for label in MAIN_CONTROLLERS + CONTEXT_CONTROLLERS:
            specs.append(RunSpec(key, label, duration=T, signals=label in MAIN_CONTROLLERS))
        for label in MAIN_CONTROLLERS:
            specs.append(RunSpec(key, label, plant="nominal", duration=T))
        for var in sensitivity_variants(quick):
            if key in var["robots"]:
                specs += _variant_specs(key, var, T)
    return sorted(specs, key=_cost, reverse=True)

"""The reproduction's summary: every run's metrics, the claims, the assumptions, as JSON.

:func:`summarize` gathers the records of
:func:`~fsmc_pin.studies.reproduce.runs.run_all` into the dict written as
``summary.json`` (and read by the tables, the report and the figures);
:func:`table_json` is the content of ``table3.json`` / ``context.json``;
:func:`assumptions` lists every value the study uses that the paper does
not print.
"""

from __future__ import annotations

import numpy as np

from ..._version import __version__
from ..scenarios import load_scenario
from ..tuning import mass_scale
from .claims import compare_boundary_layer, sensitivity_rows, verdicts
from .experiment import (
    CLAIM_THRESHOLDS,
    CONTEXT_CONTROLLERS,
    MAIN_CONTROLLERS,
    ROBOTS,
    URDF_PAYLOAD,
    fast_variant_name,
    fsmc_value,
    sensitivity_variants,
    thresholds,
)
from .runs import lookup

__all__ = ["summarize", "table_json", "assumptions", "UNITS"]

#: Metric -> its definition and unit (the ``metrics`` entry of the JSON tables).
UNITS = {
    "iae": "integral |qd - q| dt, trapezoid rule [rad s] (prismatic joints [m s])",
    "chattering_index": "total variation of the applied torque per second [N m/s] ([N/s])",
    "hf_power_share": "share of the detrended torque's power above 10 Hz [-]",
    "effort": "integral tau^2 dt over the run [N^2 m^2 s] (prismatic joints [N^2 s])",
    "effort_start": "integral tau^2 dt over [0, t_start] [N^2 m^2 s] ([N^2 s])",
    "effort_late": "integral tau^2 dt over [t_start, T] [N^2 m^2 s] ([N^2 s])",
    "hf_power_share_late": "hf_power_share over [t_start, T] [-]",
    "chattering_index_late": "chattering_index over [t_start, T] [N m/s] ([N/s])",
    "settling_time": "time after which |e| < band for good [s] (null: never)",
    "ds_input_max_late": "FSMC: max |s'| / ds_scale over [t_start, T] (Table 1's 2nd input)",
}

# The per-controller entries of the JSON tables, in this order.
_TABLE_KEYS = (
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


def _robots(records) -> dict:
    """Per robot: scenario, title, joints and every controller's baseline metrics."""
    robots = {}
    for key, (scen_name, title) in ROBOTS.items():
        base = lookup(records, key, "fsmc") or lookup(records, key, "smc")
        controllers = {}
        for label in MAIN_CONTROLLERS + CONTEXT_CONTROLLERS:
            rec = lookup(records, key, label)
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
    return robots


def _fsmc_values() -> dict:
    """The scenarios' FSMC normalization values in use (after any tuning), per robot."""
    out = {}
    for key, (scen_name, _) in ROBOTS.items():
        sc = load_scenario(scen_name)
        out[key] = {
            n: fsmc_value(sc, n) for n in ("s_scale", "ds_scale", "ds_cutoff_hz", "ds_init")
        }
    return out


def _smc_step() -> dict:
    """Per robot, ``K dt / m_min`` [rad/s]: the velocity change one sample of K sgn(s) makes."""
    out = {}
    for key, (name, _) in ROBOTS.items():
        sc = load_scenario(name)
        k = np.max(np.asarray(sc.controllers["smc"]["params"]["k"], dtype=float))
        out[key] = float(k * sc.simulation["dt"] / mass_scale(sc))
    return out


def _run_entries(records) -> list[dict]:
    """Every run: its spec, file, divergence, IAE per joint and wall time [s]."""
    return [
        {
            **rec["spec"],
            "file": None if rec["file"] is None else f"runs/{rec['file']}",
            "diverged": rec["diverged"],
            "iae": None if rec["metrics"] is None else rec["metrics"]["iae"],
            "wall_s": rec["wall_s"],
        }
        for rec in records.values()
    ]


def summarize(records, *, quick: bool, workers: int) -> dict:
    """The summary of the study (``summary.json`` without ``figures`` and ``timing``).

    Parameters
    ----------
    records : dict
        spec -> record, from :func:`~fsmc_pin.studies.reproduce.runs.run_all`.
    quick : bool
        Whether the runs are ``--quick`` ones (sets the thresholds' ``t_start``).
    workers : int
        Processes the runs went to (reported only).
    """
    robots = _robots(records)
    th = thresholds(quick)
    # Per robot and variant: the claims' outcome.
    variants = [{"name": "baseline", "assumption": "the assumptions as listed", "robots": ()}]
    variants += sensitivity_variants(quick)
    sens = sensitivity_rows(records, variants, th)
    return {
        "fsmc_pin_version": __version__,
        "quick": quick,
        "workers": workers,
        "robots": robots,
        "claims": verdicts(sens, variants),
        "vs_boundary_layer": {
            key: compare_boundary_layer(
                robots[key]["controllers"]["fsmc"], robots[key]["controllers"]["smc_bl"], th
            )
            for key in ROBOTS
        },
        "sensitivity": sens,
        "thresholds": dict(th),
        "fsmc_values": _fsmc_values(),
        "smc_step": _smc_step(),
        "smc_bl_phi": {
            key: load_scenario(ROBOTS[key][0]).controllers["smc_bl"]["params"].get("phi")
            for key in ROBOTS
        },
        "fast_substeps": next(
            (v["substeps"] for v in variants if v["name"] == fast_variant_name()), {}
        ),
        "assumptions": assumptions(th),
        "runs": _run_entries(records),
    }


def table_json(summary: dict, labels) -> dict:
    """The JSON table of controllers ``labels``: :data:`UNITS` and their metrics per robot."""
    out = {"metrics": UNITS, "robots": {}}
    for key, rob in summary["robots"].items():
        out["robots"][key] = {
            "scenario": rob["scenario"],
            "joint_names": rob["joint_names"],
            "controllers": {
                label: {k: rob["controllers"][label].get(k) for k in _TABLE_KEYS}
                for label in labels
            },
        }
    return out


def _setup_assumptions(two, sca) -> list[tuple]:
    """(assumption, value, where) of the experiments' set-up; ``two``/``sca`` the scenarios."""
    return [
        ("simulated time", f"{two.duration:g} s (both robots)", "scenario duration"),
        (
            "initial state",
            f"q(0) = {two.initial['q0']}, q'(0) = {two.initial['v0']} (both)",
            "[initial]",
        ),
        (
            "controller sample time, integration",
            f"dt = {two.simulation['dt'] * 1e3:g} ms zero-order hold; RK4 with "
            f"{two.simulation['substeps']} (two-link) / {sca.simulation['substeps']} (SCARA) "
            "steps per sample",
            "[simulation]",
        ),
        ("two-link payload mass", f"mp = {URDF_PAYLOAD:g} kg at the tip of link 2", "URDF"),
        ("SCARA link lengths", "l1 = l2 = 1 m", "URDF"),
        ("SCARA Coulomb coefficient", f"{sca.robot.get('coulomb')} as printed", "[robot]"),
        (
            "parameter change",
            f"+{two.perturbation['mass'] * 100:g} % (two-link), "
            f"+{sca.perturbation['mass'] * 100:g} % (SCARA) on every mass, inertia and friction "
            "coefficient, deterministic",
            "[perturbation]",
        ),
        (
            "disturbance",
            "d = 5 sin 3t on every joint, opposing the torque (eq. 1)",
            "[disturbance]",
        ),
        ("torque limit", "1000 N m (N) per joint, clipped", "URDF <limit effort>"),
        (
            "conventional SMC",
            "textbook SMC on the nominal model, K = k sgn(s), C = kd^-1 kp",
            "docs/paper.md U8",
        ),
    ]


def _short(value):
    """A number to 5 significant digits (the values in use are computed from the gains)."""
    return f"{value:.5g}" if isinstance(value, float) else value


def _controller_assumptions(two, sca) -> list[tuple]:
    """(assumption, value, where) of the controllers' unprinted parameters."""
    out = []
    for key, sc in (("two-link", two), ("SCARA", sca)):
        vals = ", ".join(
            f"{n} = {_short(fsmc_value(sc, n))}"
            for n in ("s_scale", "ds_scale", "ds_cutoff_hz", "ds_init")
        )
        where = "[controllers.fsmc] (unset: 0.2 k / kd, 1000 k kp / kd^2)"
        out.append((f"FSMC normalization and s' filter ({key})", vals, where))
    out.append(
        (
            "context controllers",
            f"fuzzy_smc kr = {two.controllers['fuzzy_smc']['params'].get('kr')} / "
            f"{sca.controllers['fuzzy_smc']['params'].get('kr')} (k / 2)",
            "[controllers.fuzzy_smc]",
        )
    )
    out.append(
        (
            "boundary-layer width of smc_bl",
            f"phi = {two.controllers['smc_bl']['params'].get('phi')} (two-link) / "
            f"{sca.controllers['smc_bl']['params'].get('phi')} (SCARA) rad/s (m/s): "
            "phi = rho K dt / min eig M, rho from the smc_bl study",
            "[controllers.smc_bl], docs/tuning.md",
        )
    )
    return out


def _threshold_assumptions(th: dict) -> list[tuple]:
    """(assumption, value, where) of the thresholds that turn the claims into yes/no."""
    return [
        ("response: settling band", f"|e| < {th['band']:g} rad (m) for good", "this study"),
        (
            "effort: 'the start'",
            f"first {th['t_start']:g} s; 'same' = within {th['effort_tol'] * 100:g} % on every "
            "joint",
            "this study",
        ),
        (
            "chattering-free",
            f"less than {th['hf_max'] * 100:g} % of the torque power above 10 Hz",
            "this study",
        ),
        (
            "robust",
            f"IAE on the perturbed plant at most {th['robust_max']:g} x the nominal plant's",
            "this study",
        ),
    ]


def assumptions(th: dict | None = None) -> list[dict]:
    """Every value the study uses that the paper does not print, with its value.

    Parameters
    ----------
    th : dict, optional
        Claim thresholds (default :data:`~fsmc_pin.studies.reproduce.experiment.CLAIM_THRESHOLDS`).

    Returns
    -------
    list of dict
        ``{"assumption", "value", "where"}``, in the order of the report's table.
    """
    two = load_scenario("paper_two_link")
    sca = load_scenario("paper_scara")
    th = CLAIM_THRESHOLDS if th is None else th
    rows = _setup_assumptions(two, sca) + _controller_assumptions(two, sca)
    rows += _threshold_assumptions(th)
    return [{"assumption": a, "value": v, "where": w} for a, v, w in rows]

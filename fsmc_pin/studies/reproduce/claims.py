"""The claims of Sec. 5 made measurable: per robot and variant a yes/no, then a verdict.

:func:`evaluate_claims` turns one robot's metrics into a yes/no per claim
(the rules are in the docstring of :mod:`fsmc_pin.studies.reproduce`);
:func:`sensitivity_rows` does so for the baseline and every sensitivity
variant; :func:`verdicts` reads those rows into *confirmed*, *refuted* or
*depends on*. :func:`compare_boundary_layer` is the FSMC against the
boundary-layer SMC, not a claim of the paper.
"""

from __future__ import annotations

import math

import numpy as np

from .experiment import CLAIMS, ROBOTS, short_title
from .runs import lookup, metrics_of

__all__ = ["evaluate_claims", "compare_boundary_layer", "sensitivity_rows", "verdicts"]


def _arr(x):
    """Per-joint values as floats, None (never settled) as ``inf``."""
    return np.array([math.inf if v is None else v for v in x], dtype=float)


def _fmt_time(x) -> str:
    return "never" if x is None or math.isinf(x) else f"{x:.2f}"


def _iae_claim(fsmc: dict, smc: dict) -> dict:
    ia, ib = np.array(fsmc["iae"]), np.array(smc["iae"])
    ratio = ia / ib
    return {
        "holds": bool(np.all(ia < ib)),
        "value": "IAE FSMC/SMC = " + ", ".join(f"{r:.2g}" for r in ratio),
        "numbers": {"iae_ratio": ratio.tolist()},
    }


def _response_claim(fsmc: dict, smc: dict, th: dict) -> dict:
    sa, sb = _arr(fsmc["settling_time"]), _arr(smc["settling_time"])
    faster = bool(np.all(sa <= sb) and np.any(sa < sb))
    return {
        "holds": faster,
        "value": f"settling (|e| < {th['band']:g}) FSMC "
        + ", ".join(_fmt_time(x) for x in sa)
        + " s; SMC "
        + ", ".join(_fmt_time(x) for x in sb)
        + " s",
        "numbers": {"settling_fsmc": fsmc["settling_time"], "settling_smc": smc["settling_time"]},
    }


def _effort_claim(fsmc: dict, smc: dict, th: dict) -> dict:
    if fsmc.get("effort_late") is None or smc.get("effort_late") is None:
        return {"holds": None, "value": "run shorter than t_start", "numbers": {}}
    el = np.array(fsmc["effort_late"]) / np.array(smc["effort_late"])
    es = np.array(fsmc["effort_start"]) / np.array(smc["effort_start"])
    return {
        "holds": bool(np.all(np.abs(el - 1.0) <= th["effort_tol"])),
        "value": f"effort FSMC/SMC after {th['t_start']:g} s = "
        + ", ".join(f"{r:.2f}" for r in el)
        + f"; first {th['t_start']:g} s = "
        + ", ".join(f"{r:.2f}" for r in es),
        "numbers": {"effort_ratio_late": el.tolist(), "effort_ratio_start": es.tolist()},
    }


def _chattering_claim(fsmc: dict, smc: dict, th: dict) -> dict:
    hf = np.array(fsmc["hf_power_share_late"])
    ts = f"after {th['t_start']:g} s"
    return {
        "holds": bool(np.all(hf < th["hf_max"])),
        "value": f"{ts}: share > 10 Hz [-] FSMC "
        + ", ".join(f"{x:.2f}" for x in hf)
        + " (SMC "
        + ", ".join(f"{x:.2f}" for x in smc["hf_power_share_late"])
        + "); TV(tau)/s [N m/s, N/s if prismatic] FSMC "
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


def _robust_claim(fsmc: dict, fsmc_nominal: dict | None, th: dict) -> dict:
    if fsmc_nominal is None:
        return {"holds": None, "value": "nominal-plant run missing", "numbers": {}}
    r = float(np.sum(fsmc["iae"]) / np.sum(fsmc_nominal["iae"]))
    return {
        "holds": bool(r <= th["robust_max"]),
        "value": f"IAE perturbed / nominal plant: FSMC {r:.3f}",
        "numbers": {"robust_ratio_fsmc": r},
    }


def evaluate_claims(fsmc: dict, smc: dict, fsmc_nominal: dict | None, th: dict) -> dict:
    """Per claim, for one robot: ``{"holds": bool or None, "value": str, "numbers": dict}``.

    ``fsmc``/``smc`` are :func:`~fsmc_pin.studies.reproduce.runs.run_metrics`
    dicts on the perturbed plant, ``fsmc_nominal`` FSMC's on the nominal
    plant (None: robustness not evaluated). ``holds`` is None when the runs
    needed are missing or diverged. ``th`` holds the thresholds of
    :data:`~fsmc_pin.studies.reproduce.experiment.CLAIM_THRESHOLDS` (``band``
    [rad or m], ``t_start`` [s], ``effort_tol``, ``hf_max``, ``robust_max`` [-]).
    """
    if fsmc is None or smc is None:
        return {key: {"holds": None, "value": "diverged", "numbers": {}} for key in CLAIMS}
    return {
        "iae": _iae_claim(fsmc, smc),
        "response": _response_claim(fsmc, smc, th),
        "effort": _effort_claim(fsmc, smc, th),
        "chattering": _chattering_claim(fsmc, smc, th),
        "robust": _robust_claim(fsmc, fsmc_nominal, th),
    }


def compare_boundary_layer(fsmc: dict, bl: dict, th: dict) -> dict | None:
    """FSMC against the textbook fix of SMC's chattering (``smc_bl``), for one robot.

    Not a claim of the paper: the question is whether the FSMC's freedom from
    chattering buys anything over a boundary layer of tuned width
    (docs/tuning.md). Both ``fsmc`` and ``bl`` are
    :func:`~fsmc_pin.studies.reproduce.runs.run_metrics` dicts (None or without
    ``iae``: a run diverged). Returns the IAE ratio, the chattering after the
    start (share above 10 Hz, total variation per second [N m/s]), the
    late-effort ratio, whether each is chattering-free by the claim's
    threshold ``hf_max``, and whether the FSMC tracks better on every joint
    (``fsmc_better_iae``).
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


def _sensitivity_row(records, key: str, var: dict, th: dict) -> dict:
    """The claims' outcome for robot ``key`` under variant ``var``."""
    v = var["name"]
    f = metrics_of(records, key, "fsmc", v)
    # Normalization variants change only the FSMC: SMC's baseline runs apply.
    s_var = v if lookup(records, key, "smc", v) is not None else "baseline"
    s = metrics_of(records, key, "smc", s_var)
    fn = metrics_of(records, key, "fsmc", v, "nominal")
    sn = metrics_of(records, key, "smc", s_var, "nominal")
    claims = evaluate_claims(f, s, fn, th)
    if sn is not None and s is not None and "numbers" in claims["robust"]:
        r = float(np.sum(s["iae"]) / np.sum(sn["iae"]))
        claims["robust"]["numbers"]["robust_ratio_smc"] = r
        if claims["robust"]["holds"] is not None:
            claims["robust"]["value"] += f", SMC {r:.3f}"
    return {
        "variant": v,
        "assumption": var["assumption"],
        "robot": key,
        "iae_fsmc": None if f is None else f["iae"],
        "iae_smc": None if s is None else s["iae"],
        "claims": claims,
    }


def sensitivity_rows(records, variants: list[dict], th: dict) -> list[dict]:
    """Per variant (the baseline first, then ``variants[1:]``) and robot it touches: the claims.

    Parameters
    ----------
    records : dict
        spec -> record, from :func:`~fsmc_pin.studies.reproduce.runs.run_all`.
    variants : list of dict
        ``{"name": "baseline", ...}`` followed by
        :func:`~fsmc_pin.studies.reproduce.experiment.sensitivity_variants`.
    th : dict
        Claim thresholds.
    """
    sens = []
    for var in variants:
        for key in ROBOTS:
            if var["name"] != "baseline" and key not in var["robots"]:
                continue
            sens.append(_sensitivity_row(records, key, var, th))
    return sens


def _overall(h: dict):
    # The claims are made for both robots: a claim holds if it holds on each.
    if any(v is None for v in h.values()):
        return None
    return all(h.values())


def _verdict(ckey: str, statement: str, sens: list[dict], variants: list[dict]) -> dict:
    """Verdict of claim ``ckey`` from the sensitivity rows (see :func:`verdicts`)."""
    base = {row["robot"]: row["claims"][ckey] for row in sens if row["variant"] == "baseline"}
    base_h = {k: b["holds"] for k, b in base.items()}
    base_all = _overall(base_h)
    flips, per_robot_changes = [], []
    for var in variants[1:]:
        rows = [r for r in sens if r["variant"] == var["name"]]
        h = dict(base_h)  # a robot the variant does not touch keeps its baseline outcome
        for row in rows:
            h[row["robot"]] = row["claims"][ckey]["holds"]
            if row["claims"][ckey]["holds"] != base_h[row["robot"]]:
                per_robot_changes.append(f"{var['name']} ({short_title(row['robot'])})")
        o = _overall(h)
        if o is not None and base_all is not None and o != base_all:
            flips.append(var)
    if base_all is None:
        verdict = "undetermined (a run diverged or is too short)"
    elif flips:
        names = sorted({v["assumption"] for v in flips})
        verdict = "depends on " + "; ".join(names)
    else:
        verdict = "confirmed" if base_all else "refuted"
    return {
        "claim": statement,
        "per_robot": {k: {"holds": b["holds"], "value": b["value"]} for k, b in base.items()},
        "verdict": verdict,
        "changes_under": [v["name"] for v in flips],
        "per_robot_changes": per_robot_changes,
    }


def verdicts(sens: list[dict], variants: list[dict]) -> dict:
    """Per claim: the statement, the baseline outcome per robot and the verdict.

    *confirmed* if the claim holds (on both robots) at the baseline and
    under every variant, *refuted* if it fails at the baseline and under
    every variant, else *depends on* the assumptions of the variants that
    change the outcome. ``sens`` is :func:`sensitivity_rows`' output for
    ``variants``.
    """
    return {ckey: _verdict(ckey, statement, sens, variants) for ckey, statement in CLAIMS.items()}

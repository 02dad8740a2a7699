"""How fast do the joints of an ``fsmc-pin init`` scenario move in closed loop?

Usage:

    python benchmarks/init_speed_study.py --cache DIR                 # the URDF's velocity box
    python benchmarks/init_speed_study.py --cache DIR --box reference # init's default box
    python benchmarks/init_speed_study.py --cache DIR --json raw.json --jobs 2

The gain rule bounds ``|H(q')|`` and ``|N(q, q') q'|`` over a velocity box;
the Coriolis bound grows as the square of the box, so a URDF that allows
1000 rad/s gives a switching gain no motor can give. ``fsmc-pin init``
knows the motion it asks for: its reference. This study measures, on every
arm of the survey (benchmarks/arms_manifest.toml, the packages in
``--cache`` as ``benchmarks/arms_survey.py`` fetches them, with the
manifest's locks, folders and repairs) and on the example-robot-data arms
of :data:`ERD_ARMS`, every built-in controller of the ``init`` scenario,
how the joints' peak speed in closed loop compares with the reference's:

* ``own``: ``max_t |q'_i| / max_t |q'_d,i|`` per joint;
* ``arm``: ``max_t |q'_i| / max_j max_t |q'_d,j|`` (joints of one kind: a
  revolute joint against the arm's revolute joints) per joint;
* ``box``: ``max_t |q'_i|`` over the gain rule's velocity box of the
  joint: at most 1 where the box held.

It never looks at tracking errors or at which controller does better: a
run that diverges carries no speed and is counted apart. ``--box`` picks
the velocity box the scenario's gains were computed over: ``urdf`` (the
file's velocity limits, the rule before this study) or ``reference``
(init's default since this study). With ``--box reference --factor F``
for F on a grid, init's factor
:data:`fsmc_pin.studies.scenarios.template_arm.SPEED_FACTOR` is the
smallest F whose box holds (``box`` <= 1) on 90 % of the joints of the runs
(docs/arms.md gives the figures).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import tomllib

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

#: Known arms (example-robot-data's and bundled) added to the survey's.
ERD_ARMS = ("ur3", "ur5", "ur10", "panda", "kinova", "z1", "xarm7", "so101", "double_pendulum")


def _arms(manifest: Path, cache: Path) -> list[dict]:
    import arms_survey as survey

    data = tomllib.loads(manifest.read_text())
    packages = {p["name"]: p for p in data.get("package", [])}
    out = []
    for arm in data.get("arm", []):
        pkg = packages[arm["package"]]
        root = cache / "pkgs" / f"{pkg['name']}-{pkg['version']}"
        if not root.is_dir():
            raise SystemExit(f"{root}: missing; run arms_survey.py --cache {cache} first")
        out.append(
            {
                "id": arm["id"],
                "spec": str(root / arm["path"]),
                "locks": list(arm.get("locks", [])),
                "package_dirs": survey.package_dirs(arm, root, cache),
                "repairs": list(arm.get("repair", [])),
            }
        )
    out += [
        {"id": f"erd_{n}", "spec": n, "locks": [], "package_dirs": [], "repairs": []}
        for n in ERD_ARMS
    ]
    return out


def _kind_peak(peak, kinds):
    """Per joint, the largest peak among the joints of its kind."""
    peak, kinds = np.asarray(peak), np.asarray(kinds)
    return np.array([peak[kinds == k].max() for k in kinds])


def study_arm(arm: dict, box: str, duration: float, factor: float | None) -> dict:
    """Write the arm's init scenario, run every controller, return the speed ratios."""
    from fsmc_pin import FsmcError, load_scenario
    from fsmc_pin.studies.scenarios import template_arm
    from fsmc_pin.studies.scenarios.template import render_scenario, scenario_plan

    if factor is not None:  # the study's grid: init's factor set for this process only
        template_arm.SPEED_FACTOR = factor

    warnings.simplefilter("ignore")
    rec = {"id": arm["id"], "runs": {}, "error": None}
    try:
        plan = scenario_plan(
            arm["spec"],
            locked_joints=arm["locks"],
            package_dirs=arm["package_dirs"],
            repairs=arm["repairs"],
            duration=duration,
            velocity_limits="urdf" if box == "urdf" else None,
        )
        text = render_scenario(plan)
        vbox = np.asarray(plan.rule.scales.velocity_limit, dtype=float)
    except FsmcError as exc:
        rec["error"] = f"init: {exc}"
        return rec
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.toml"
        path.write_text(text)
        scenario = load_scenario(str(path))
        robot = scenario.nominal_robot()
        kinds = list(robot.joint_types)
        rec["nv"] = robot.nv
        for label in scenario.controllers:
            try:
                res = scenario.run(label)
            except FsmcError as exc:
                rec["runs"][label] = {"status": type(exc).__name__}
                continue
            v, vd = np.abs(res.v), np.abs(res.vd)
            if not np.all(np.isfinite(v)):
                rec["runs"][label] = {"status": "nonfinite"}
                continue
            peak, peak_d = v.max(axis=0), vd.max(axis=0)
            rec["runs"][label] = {
                "status": "ok",
                "peak": peak.tolist(),
                "peak_ref": peak_d.tolist(),
                "own": (peak / np.maximum(peak_d, 1e-300)).tolist(),
                "arm": (peak / _kind_peak(peak_d, kinds)).tolist(),
                "box": vbox.tolist(),
                "in_box": (peak / vbox).tolist(),
            }
    return rec


def _quantiles(x) -> str:
    x = np.sort(np.asarray(x))
    if x.size == 0:
        return "-"
    q = [np.quantile(x, p) for p in (0.5, 0.9, 0.99)]
    return " / ".join(f"{v:.3g}" for v in [*q, x[-1]])


def report(records: list[dict], box: str) -> str:
    own, arm, inside, worst, counts, diverged = [], [], [], [], {}, []
    for r in records:
        for label, run in r["runs"].items():
            counts[run["status"]] = counts.get(run["status"], 0) + 1
            if run["status"] != "ok":
                diverged.append(f"{r['id']}:{label}")
                continue
            own += run["own"]
            arm += run["arm"]
            inside += run["in_box"]
            worst.append((max(run["in_box"]), r["id"], label))
    worst.sort(reverse=True)
    lines = [
        f"velocity box: {box}; arms: {len(records)} "
        f"({sum(r['error'] is not None for r in records)} refused by init); runs: {counts}",
        "",
        "| ratio | joints | median / 90 % / 99 % / largest |",
        "| --- | --- | --- |",
        f"| own: peak speed / the joint's reference peak | {len(own)} | {_quantiles(own)} |",
        f"| arm: peak speed / the arm's reference peak | {len(arm)} | {_quantiles(arm)} |",
        f"| box: peak speed / the gain rule's velocity box | {len(inside)} | "
        f"{_quantiles(inside)} |",
        "",
        f"joints inside the box (peak speed <= box): {np.mean(np.asarray(inside) <= 1):.1%}; "
        "largest `box` ratios: " + ", ".join(f"{a:.3g} ({i}, {c})" for a, i, c in worst[:8]),
        "",
        f"diverged ({len(diverged)}): " + (", ".join(diverged) or "none"),
    ]
    for r in records:
        if r["error"]:
            lines.append(f"- {r['id']}: {r['error'][:160]}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cache", type=Path, required=True, help="arms_survey.py's cache folder")
    p.add_argument("--manifest", type=Path, default=HERE / "arms_manifest.toml")
    p.add_argument("--box", choices=("urdf", "reference"), default="urdf")
    p.add_argument(
        "--factor",
        type=float,
        default=None,
        help="with --box reference: the factor of the reference's peak speed (default: init's)",
    )
    p.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    p.add_argument("--jobs", type=int, default=1, help="arms studied at once")
    p.add_argument("--only", action="append", default=[], metavar="ID")
    p.add_argument("--json", type=Path, help="write the raw records here")
    args = p.parse_args(argv)
    arms = [a for a in _arms(args.manifest, args.cache) if not args.only or a["id"] in args.only]
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"  # one thread per worker: --jobs N uses N cores
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        futures = [pool.submit(study_arm, a, args.box, args.duration, args.factor) for a in arms]
        records = [f.result() for f in futures]
    if args.json:
        args.json.write_text(json.dumps(records, indent=1))
    box = args.box if args.factor is None else f"{args.box}, factor {args.factor:g}"
    print(report(records, box))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Your own URDF, end to end: load, check, scale the gains, run, sweep.

Runs the same steps a user types at the shell, through ``fsmc_pin.cli.main``
(so each step is one ``fsmc-pin`` command, printed before it runs):

1. ``fsmc-pin info my_arm.urdf``: joints, limits, friction, masses;
2. ``fsmc-pin check my_arm.urdf``: Properties 1-6 of the paper and the
   bounds (k1 = max eigenvalue of M, gravity bound, ...) on this arm;
3. ``python arm_gains.py my_arm.urdf --pose ... --toml my_arm.toml``: kp, kd
   from M(q*) and k from the gravity torque (docs/arms.md), written as a
   scenario file;
4. ``fsmc-pin run my_arm.toml``: every controller once on the +15 % plant;
5. ``fsmc-pin sweep my_arm.toml --samples 16``: the FSMC and the SMC on 16
   random plants, resumable (run the script again: nothing is recomputed).

Usage::

    python examples/own_urdf/run_my_arm.py [--out DIR] [--samples N] [--duration T]

Afterwards ``fsmc-pin view DIR/run/my_arm_fsmc.npz`` animates a run.

Step 3 can also be ``fsmc-pin init my_arm.urdf --out my_arm.toml``: a pose
chosen for you and every controller with a gain rule, its gains checked at
the sample time (docs/arms.md, "A scenario for any arm: fsmc-pin init").
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from fsmc_pin.cli import main as fsmc_pin

HERE = Path(__file__).resolve().parent
URDF = HERE / "my_arm.urdf"
# A working pose well inside the limits, elbow bent (away from the
# stretched-arm singularity); the reference is small sinusoids around it.
POSE = [0.3, 0.6, -1.2]


def step(argv) -> None:
    print(f"\n$ fsmc-pin {shlex.join(str(a) for a in argv)}", flush=True)
    status = fsmc_pin([str(a) for a in argv])
    if status != 0:
        raise SystemExit(f"fsmc-pin {argv[0]} failed with status {status}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="my_arm_output", help="folder for everything written")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated time per run [s]")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    step(["info", URDF])
    step(["check", URDF, "--samples", "300", "--json", out / "check.json"])

    import arm_gains  # beside this script

    toml = out / "my_arm.toml"
    gains_argv = [str(URDF), "--pose", *map(str, POSE), "--name", "my_arm", "--toml", str(toml)]
    gains_argv += ["--duration", str(args.duration)]
    print(f"\n$ python arm_gains.py {shlex.join(gains_argv)}", flush=True)
    arm_gains.main(gains_argv)

    step(["run", toml, "--out", out / "run"])
    step(
        ["sweep", toml, "--samples", args.samples, "-c", "fsmc", "-c", "smc"]
        + ["--out", out / "sweep"]
    )
    print(f"\nsweep report: {out / 'sweep' / 'summary.md'}")
    print(f"animate a run: fsmc-pin view {out / 'run' / 'my_arm_fsmc.npz'}")
    return 0


if __name__ == "__main__":
    import sys

    sys.path.insert(0, str(HERE))
    raise SystemExit(main())

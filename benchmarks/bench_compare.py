"""Compare throughput: the two paper scenarios, every controller with a gain rule, N plants.

Times, in one run of this script:

1. ``compare``: :func:`fsmc_pin.studies.compare.compare` over ``paper_two_link``
   and ``paper_scara`` with ``gains="auto"`` and every registered controller
   that has a gain rule (``suggest_params``), N = 20 plants, K = 2 workers,
   figures included, into a fresh folder;
2. ``resume``: the same call again on the finished folder (nothing is
   recomputed: the leaderboard and figures only).

It prints the wall time of each, the number of runs, the CPU seconds the
workers report per run (independent of the machine's load), the load
average, and the time scaled to 12 controllers (the issue's target: under
2 minutes on 2 cores) from the measured per-run cost when fewer are
registered.

Usage::

    python benchmarks/bench_compare.py [--samples 20] [--workers 2] [--duration T]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

SCENARIOS = ("paper_two_link", "paper_scara")
TARGET_CONTROLLERS = 12
TARGET_S = 120.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=None, help="[s], default the scenarios'")
    args = ap.parse_args(argv)

    from fsmc_pin.analysis.gains import has_gain_rule
    from fsmc_pin.control.registry import available_controllers
    from fsmc_pin.studies.compare import compare

    names = [i.name for i in available_controllers() if has_gain_rule(i.cls)]
    tmp = Path(tempfile.mkdtemp(prefix="bench_compare_"))
    try:
        kw = dict(
            controllers=names,
            samples=args.samples,
            duration=args.duration,
            gains="auto",
            workers=args.workers,
            progress=False,
        )
        t0 = time.perf_counter()
        board = compare(SCENARIOS, tmp / "out", **kw)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        compare(SCENARIOS, tmp / "out", **kw)
        again = time.perf_counter() - t0
        cpu = 0.0
        for folder in board["folders"].values():
            for line in (tmp / "out" / folder / "samples.jsonl").read_text().splitlines():
                cpu += json.loads(line)["cpu_s"]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    runs = len(SCENARIOS) * len(names) * args.samples
    scaled = first * TARGET_CONTROLLERS / len(names)
    print(f"controllers ({len(names)}): {', '.join(names)}")
    print(f"scenarios: {', '.join(SCENARIOS)}; N = {args.samples}; workers = {args.workers}")
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")
    print(f"compare: {first:.1f} s wall for {runs} runs ({runs / first:.1f} runs/s)")
    print(f"worker CPU per run: {cpu / runs * 1e3:.0f} ms")
    print(f"resume of the finished folder: {again:.2f} s wall ({again / first:.1%} of the first)")
    verdict = "meets" if scaled <= TARGET_S else "misses"
    print(
        f"scaled to {TARGET_CONTROLLERS} controllers: {scaled:.0f} s "
        f"({verdict} the {TARGET_S:.0f} s target)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Cost per call of the fuzzy engine and of the controllers built on it.

Times, in the same run, the numpy reference (all 49 rules, all breakpoints of
the supervisor's centroid) and the compiled fast path (closed form of the
active rules), for n = 2 and n = 7 joints, and prints their ratio. One
"engine call" is what the adaptive FSMC needs per sample: the table and the
supervisor gain on n joints. Then the whole controller step (AdaptiveFSMC
and FuzzySMC) against PD, the cheapest controller, as the in-run baseline.

Usage::

    python benchmarks/bench_fuzzy.py [--repeat 5] [--number 2000]

The numba compile (or cache load) happens before timing and is reported.
"""

from __future__ import annotations

import argparse
import sys
import time
import timeit
from functools import partial
from types import SimpleNamespace

import numpy as np


def best_us(fn, number: int, repeat: int) -> float:
    """Best-of-``repeat`` mean time of one call [us]."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def engine_times(fuzzy, n: int, rng, number: int, repeat: int):
    """(n, numpy reference, public fast API, controller hot path) [us per call]."""
    s, ds, z = rng.uniform(-1.3, 1.3, (3, n))
    table, kf = np.empty(n), np.empty(n)

    def ref():
        fuzzy.fsmc_table_reference(s, ds)
        fuzzy.supervisor_gain_reference(z)

    def public():
        fuzzy.fsmc_table(s, ds)
        fuzzy.supervisor_gain(z)

    def engine():
        fuzzy._engine(s, ds, z, table, kf)

    return (
        n,
        best_us(ref, max(number // 10, 50), repeat),
        best_us(public, number, repeat),
        best_us(engine, number, repeat),
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--number", type=int, default=2000)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    from fsmc_pin.control import PD, AdaptiveFSMC, FuzzySMC, fuzzy

    t_import = time.perf_counter() - t0
    numba_loaded = "numba" in sys.modules
    t0 = time.perf_counter()
    fast = fuzzy.fast_path_available()
    fuzzy.fsmc_table(np.zeros(2), np.zeros(2))
    fuzzy.supervisor_gain(np.zeros(2))
    fuzzy._engine(np.zeros(2), np.zeros(2), np.zeros(2), np.empty(2), np.empty(2))
    t_jit = time.perf_counter() - t0
    print(
        f"import fsmc_pin.control: {t_import * 1e3:.0f} ms "
        f"(numba {'already' if numba_loaded else 'not yet'} imported)"
    )
    print(f"fast path: {'numba' if fast else 'NOT AVAILABLE'}; compile/cache load {t_jit:.2f} s")
    print()

    rng = np.random.default_rng(0)
    rows = [engine_times(fuzzy, n, rng, args.number, args.repeat) for n in (2, 7)]
    print("fuzzy engine per call (table + supervisor on n joints) [us]")
    head = ("n", "numpy ref", "fast API", "hot path", "ref/API", "ref/hot")
    print("{:>3} {:>10} {:>10} {:>10} {:>8} {:>8}".format(*head))
    for n, t_ref, t_pub, t_eng in rows:
        print(
            f"{n:>3} {t_ref:>10.2f} {t_pub:>10.2f} {t_eng:>10.2f} "
            f"{t_ref / t_pub:>8.1f} {t_ref / t_eng:>8.1f}"
        )
    print("target: <= 5 us per call at n = 7")
    print()

    print("controller step [us] (model-free, state already in float64 arrays)")
    print(f"{'n':>3} {'PD':>8} {'FuzzySMC':>9} {'AdaptiveFSMC':>13} {'FSMC/PD':>8}")
    for n in (2, 7):
        robot = SimpleNamespace(nv=n, joint_names=[f"j{i}" for i in range(n)])
        state = (0.0, *rng.uniform(-0.5, 0.5, (5, n)))
        t_pd, t_fz, t_fs = (
            best_us(partial(c, *state), args.number, args.repeat)
            for c in (
                PD(robot, 55.0, 22.0),
                FuzzySMC(robot, 55.0, 22.0, 25.0),
                AdaptiveFSMC(robot, 55.0, 22.0, 50.0),
            )
        )
        print(f"{n:>3} {t_pd:>8.2f} {t_fz:>9.2f} {t_fs:>13.2f} {t_fs / t_pd:>8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

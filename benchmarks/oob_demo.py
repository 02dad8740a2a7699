"""A control law that writes outside its arrays, run through the real command line, many times.

Usage: python benchmarks/oob_demo.py [--runs 20] [--scenario paper_two_link]
                                     [--duration 1] [--variant NAME ...] [--jobs 1]

Writes a plugin file (into a temporary folder) with one controller per
variant below, each a PD law plus one write outside its arrays, and runs
``fsmc-pin run SCENARIO --controller FILE:Class`` (the console script of
this Python, in a subprocess, outputs in the temporary folder) ``--runs``
times per variant. The bar, every run: exit status 2 (a controller error),
exactly one line on stderr, no signal or core dump (returncode < 0, 134 or
139). Prints, per variant, the statuses seen, the stderr line counts, the
crashes and the stderr line(s); exit status 0 if every variant met the bar,
else 1.

The variants (``t > 0.5`` writes only after the first sample, which the
compiled engine's Python-side probe of sample 0 does not see; the loop's own
bounds checks do, and the run is redone in Python, which reports the sample):

  past_signal       ``s[i + 1] = e``: one past the end of the signal s, at sample 0
  far_past_tau      ``tau[i + 1000] = 1.0``: far past the buffer, at sample 0
  late_past_signal  ``if t > 0.5: s[q.size] = 1.0``: one past s, after sample 0
  late_far_tau      ``if t > 0.5: tau[q.size + 1000] = 1.0``: far past the buffer,
                    after sample 0 (past every guard cell)
  late_before_tau   ``if t > 0.5: tau[-1000] = 1.0``: far before the buffer
                    (numba wraps a negative index), after sample 0

Core files are switched off in the children (RLIMIT_CORE = 0) and compiled
laws go to a cache folder inside the temporary folder.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

#: variant name -> (controller class, the out-of-bounds statement, its indentation level).
VARIANTS = {
    "past_signal": ("PastSignal", "s[i + 1] = e", 2),
    "far_past_tau": ("FarPastTau", "tau[i + 1000] = 1.0", 2),
    "late_past_signal": ("LatePastSignal", "if t > 0.5:\n        s[q.size] = 1.0", 1),
    "late_far_tau": ("LateFarTau", "if t > 0.5:\n        tau[q.size + 1000] = 1.0", 1),
    "late_before_tau": ("LateBeforeTau", "if t > 0.5:\n        tau[-1000] = 1.0", 1),
}
REQUIRED = tuple(VARIANTS)  # every variant must meet the bar

_HEADER = '''"""Controllers whose laws write outside their arrays (written by oob_demo.py)."""

from fsmc_pin.control import Controller, as_gain, control_law


class _PD(Controller):
    signal_names = ("s",)
    signal_units = {"s": "rad"}

    def __init__(self, robot, kp=55.0, kd=22.0, dt=1e-3):
        super().__init__(robot, dt)
        self.kp = as_gain(kp, self.n, "kp")
        self.kd = as_gain(kd, self.n, "kd")
'''

_LAW = """

@control_law
def {name}(t, q, v, qd, vd, kp, kd, tau, s):
    for i in range(q.size):
        e = qd[i] - q[i]
        s[i] = e
        tau[i] = kp[i] * e + kd[i] * (vd[i] - v[i])
{bad}


class {cls}(_PD):
    name = "{name}"
    law = {name}
"""


def plugin_source(variants) -> str:
    """The plugin file's text: one law and one controller class per variant."""
    text = _HEADER
    for name in variants:
        cls, bad, level = VARIANTS[name]
        text += _LAW.format(name=name, cls=cls, bad="    " * level + bad)
    return text


def cli_command() -> list[str]:
    """The ``fsmc-pin`` console script of this Python (else the one on PATH)."""
    here = Path(sys.executable).parent / "fsmc-pin"
    found = str(here) if here.exists() else shutil.which("fsmc-pin")
    if found is None:
        raise SystemExit("oob_demo.py: error: no fsmc-pin command (pip install -e .)")
    return [found]


def _no_core() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def run_once(cmd, cwd: Path, env) -> tuple[int, list[str]]:
    """(returncode, stderr lines) of one run of ``cmd`` in ``cwd``."""
    out = subprocess.run(
        cmd, cwd=cwd, env=env, capture_output=True, text=True, preexec_fn=_no_core, timeout=600
    )
    return out.returncode, out.stderr.splitlines()


def crashed(rc: int) -> bool:
    """A signal (negative returncode) or a shell's 128 + SIGABRT / SIGSEGV."""
    return rc < 0 or rc in (134, 139)


def import_failed(lines: list[str]) -> bool:
    """True if stderr is a traceback of the package failing to import (not the law's doing)."""
    return bool(lines) and lines[0].startswith("Traceback") and "ImportError" in lines[-1]


def run_variant(name, plugin: Path, args, env, work: Path) -> dict:
    """Run variant ``name`` ``args.runs`` times; the statuses, line counts and stderr lines."""
    cls = VARIANTS[name][0]
    folder = work / name
    folder.mkdir()

    def one(k):
        cmd = [*cli_command(), "run", args.scenario, "--controller", f"{plugin}:{cls}"]
        cmd += ["--duration", f"{args.duration:g}", "--out", str(folder / f"out{k}")]
        return run_once(cmd, work, env)

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(one, range(args.runs)))
    codes = [rc for rc, _ in results]
    counts = [len(lines) for _, lines in results]
    messages = Counter((rc, "\n".join(lines) or "(no stderr)") for rc, lines in results)
    ok = all(rc == 2 for rc in codes) and all(c == 1 for c in counts)
    return {
        "codes": Counter(codes),
        "counts": Counter(counts),
        "crashes": sum(crashed(rc) for rc in codes),
        "import_failures": sum(import_failed(lines) for _, lines in results),
        "messages": messages,
        "ok": ok,
    }


def report(name: str, r: dict, runs: int) -> None:
    """Print one variant's outcome."""
    cls, bad, _ = VARIANTS[name]
    verdict = "OK" if r["ok"] else "FAILS THE BAR"
    statuses = ", ".join(f"{rc} x{n}" for rc, n in sorted(r["codes"].items()))
    counts = ", ".join(f"{c} x{n}" for c, n in sorted(r["counts"].items()))
    print(f"{name} ({cls}: {' '.join(bad.split())})  [{verdict}]")
    print(f"  runs {runs}; exit statuses: {statuses}")
    print(f"  stderr lines per run: {counts}")
    print(f"  crashes (signal, 134 or 139): {r['crashes']}")
    if r["import_failures"]:
        print(
            f"  of which {r['import_failures']} failed to import fsmc_pin before any law ran "
            "(a traceback ending in ImportError: the package changed on disk during the run?)"
        )
    for (rc, text), n in sorted(r["messages"].items(), key=lambda kv: -kv[1]):
        shown = text.replace("\n", "\n      ")
        print(f"  exit {rc}, stderr (x{n}): {shown}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog=Path(__file__).name, description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20, help="runs per variant (default 20)")
    ap.add_argument("--scenario", default="paper_two_link", help="bundled scenario or .toml")
    ap.add_argument("--duration", type=float, default=1.0, help="simulated s (default 1)")
    ap.add_argument(
        "--variant",
        action="append",
        choices=sorted(VARIANTS),
        help="a variant to run (repeatable; default: all)",
    )
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (default 1)")
    args = ap.parse_args(argv)
    variants = args.variant or list(VARIANTS)
    with tempfile.TemporaryDirectory(prefix="fsmc_pin_oob_") as tmp:
        work = Path(tmp)
        plugin = work / "oob_laws.py"
        plugin.write_text(plugin_source(variants))
        env = {**os.environ, "FSMC_PIN_CACHE_DIR": str(work / "cache")}
        print(f"fsmc-pin run {args.scenario} --duration {args.duration:g}, {args.runs} runs each")
        results = {}
        for name in variants:
            results[name] = run_variant(name, plugin, args, env, work)
            report(name, results[name], args.runs)
    bad = [name for name, r in results.items() if not r["ok"]]
    print("all variants: exit 2 with one stderr line, every run" if not bad else
          f"variants failing the bar: {', '.join(bad)}")  # fmt: skip
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

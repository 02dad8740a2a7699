"""The package's shape in numbers: the figures docs/architecture.md and issue 21 quote.

Run from the repository root::

    python benchmarks/house_metrics.py            # tree, sizes, private imports
    python benchmarks/house_metrics.py --tests    # also the fast loop's time and coverage

It prints Markdown. A "private import" is a name that starts with one
underscore (not a dunder) imported from another module of the package, at any
depth of the importing file: the count issue 21 wants at 0. A private module
(``_common.py``) imported from outside its own package is counted beside it.
The largest function skips the compiled (numba) loops, by the rule
tests/project/test_layout.py uses.
"""

from __future__ import annotations

import argparse
import ast
import re
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fsmc_pin"
# Compiled (numba) loops are long on purpose: one function, no calls per sample.
COMPILED = {"_jit", "numba.njit", "kernel_step", "cached_njit"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module an ``ImportFrom`` reads from."""
    if node.level == 0:
        return node.module or ""
    base = importer.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def private_imports(modules: dict[str, Path]) -> tuple[list[str], list[str]]:
    names, private_modules = [], []
    for importer, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            source = resolve(importer, is_package, node)
            if not source.startswith("fsmc_pin"):
                continue
            for alias in node.names:
                target = f"{source}.{alias.name}"
                if target in modules:  # a module, not a name
                    owner = target.rsplit(".", 1)[0]
                    if _private(alias.name) and not importer.startswith(owner):
                        private_modules.append(f"{importer} <- {target}")
                elif _private(alias.name) and source != importer:
                    names.append(f"{importer} <- {source}.{alias.name}")
            leaf = source.rsplit(".", 1)[-1]
            owner = source.rsplit(".", 1)[0]
            if _private(leaf) and source in modules and not importer.startswith(owner):
                private_modules.append(f"{importer} <- {source}")
    return names, private_modules


def code_lines(fn: ast.AST) -> int:
    lines = fn.end_lineno - fn.lineno + 1
    first = fn.body[0]
    if isinstance(first, ast.Expr) and isinstance(getattr(first, "value", None), ast.Constant):
        if isinstance(first.value.value, str):
            lines -= first.end_lineno - first.lineno + 1
    return lines


def function_sizes(modules: dict[str, Path]) -> list[tuple[int, str, int]]:
    """(code lines, module.function, line) of every function outside the compiled loops."""
    found = []
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            decorators = {ast.unparse(d).split("(")[0] for d in node.decorator_list}
            if decorators & COMPILED or node.name == "closed_loop":
                continue
            found.append((code_lines(node), f"{name}.{node.name}", node.lineno))
    return found


def package_modules() -> dict[str, Path]:
    """Module name -> file, for every module of fsmc_pin."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def fast_loop() -> tuple[float, str]:
    """Wall time [s] of ``pytest -m "not slow"`` with coverage, and the total."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-m", "not slow", "-p", "no:cacheprovider"]
    cmd += ["--cov=fsmc_pin", "--cov-report=term"]
    start = time.perf_counter()
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - start
    total = re.search(r"^TOTAL\s.*?(\d+(?:\.\d+)?%)\s*$", out.stdout, re.M)
    tail = out.stdout.strip().splitlines()[-1] if out.stdout.strip() else out.stderr[-300:]
    return wall, f"{total.group(1) if total else '?'} ({tail})"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tests", action="store_true", help="also time the fast loop")
    parser.add_argument("--list", action="store_true", help="list every private import")
    args = parser.parse_args(argv)
    modules = package_modules()
    lines = {name: len(p.read_text().splitlines()) for name, p in modules.items()}

    print("## Tree (modules and lines per package)\n")
    print("| package | modules | lines |\n|---|---:|---:|")
    per_package = defaultdict(lambda: [0, 0])
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        per_package[package][0] += 1
        per_package[package][1] += lines[name]
    for package, (n, total) in sorted(per_package.items()):
        print(f"| `{package}` | {n} | {total} |")

    sizes = sorted(lines.values())
    print(f"\n## Modules\n\n{len(sizes)} modules, {sum(sizes)} lines;")
    print(f"median {sizes[len(sizes) // 2]}, over 400 lines: {sum(s > 400 for s in sizes)}.")
    print("\n| largest modules | lines |\n|---|---:|")
    for name in sorted(lines, key=lines.get, reverse=True)[:5]:
        print(f"| `{name}` | {lines[name]} |")
    print("\n| largest functions (outside the numba loops) | lines |\n|---|---:|")
    for n, name, _ in sorted(function_sizes(modules), reverse=True)[:3]:
        print(f"| `{name}` | {n} |")

    names, private_modules = private_imports(modules)
    print(f"\n## Private imports\n\nunderscore names imported from another module: {len(names)}")
    print(f"private modules imported from outside their package: {len(private_modules)}")
    if args.list:
        for line in names + private_modules:
            print(f"- `{line}`")
    if args.tests:
        wall, cov = fast_loop()
        print(f'\n## Fast loop\n\n`pytest -m "not slow"`: {wall:.0f} s wall; coverage {cov}')
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

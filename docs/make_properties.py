"""Regenerate the outputs shown in docs/properties.md.

Run from the repository root::

    python docs/make_properties.py

Each block of the document between ``<!-- BEGIN name -->`` and
``<!-- END name -->`` is replaced by the output of the command or check
named in the block; the prose around the blocks is left alone.
"""

from __future__ import annotations

import contextlib
import io
import re
import sys
from pathlib import Path

import numpy as np

from fsmc_pin.analysis.properties import ClosedFormModel, check_properties
from fsmc_pin.cli import main as cli_main
from fsmc_pin.cli._common import format_table
from fsmc_pin.files import write_atomic

DOC = Path(__file__).with_name("properties.md")
g0 = 9.81

# The paper's printed equations (Sec. 5.1 and 5.2) with the corrections of docs/paper.md
# corrections of M / D, as typed in tests/analysis/test_properties.py.
m1 = m2 = 1.0
l1 = l2 = 1.0
lc1 = lc2 = 0.5
I1 = I2 = 0.2
mp = 0.5


def two_link_M(q):
    c2 = np.cos(q[1])
    A11 = I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
    A11 += mp * (l1**2 + 2 * l1 * l2 * c2 + l2**2)
    A12 = I2 + m2 * (l1 * lc2 * c2 + lc2**2) + mp * (l1 * l2 * c2 + l2**2)
    return np.array([[A11, A12], [A12, I2 + m2 * lc2**2 + mp * l2**2]])


def two_link_N(b):
    return lambda q, v: b(q) * np.array([[-v[1], -(v[0] + v[1])], [v[0], 0.0]])


def two_link_G(q):
    k = m2 * lc2 + mp * l2
    G1 = (m1 * lc1 + m2 * l1 + mp * l1) * g0 * np.cos(q[0]) + k * g0 * np.cos(q[0] + q[1])
    return np.array([G1, k * g0 * np.cos(q[0] + q[1])])


s1, s2, s3 = 1.0, 0.8, 0.5


def scara_D(q):
    c2 = np.cos(q[1])
    D11 = l1**2 * s1 / 3 + (l1**2 + l1 * l2 * c2 + l2**2 / 3) * s2
    D11 += (l1**2 + 2 * l1 * l2 * c2 + l2**2) * s3
    D12 = -(0.5 * l1 * l2 * c2 + l2**2 / 3) * s2 - (l1 * l2 * c2 + l2**2) * s3
    return np.array([[D11, D12, 0], [D12, l2**2 * s2 / 3 + l2**2 * s3, 0], [0, 0, s3]])


def scara_C_printed(q, v):
    k = l1 * l2 * np.sin(q[1])
    C11 = -k * v[1] * s2 - 2 * k * v[1] * s3
    C12 = -0.5 * k * v[1] * s2 - k * v[1] * s3
    C21 = -0.5 * k * v[0] * s2 - k * v[0] * s3
    return np.array([[C11, C12, 0], [C21, 0, 0], [0, 0, 0]])


def scara_C_errata(q, v):
    beta = (s2 / 2 + s3) * l1 * l2 * np.sin(q[1])
    return np.array([[-beta * v[1], -beta * (v[0] - v[1]), 0], [beta * v[0], 0, 0], [0, 0, 0]])


def scara_G(q):
    return np.array([0.0, 0.0, -s3 * g0])


def run_cli(argv) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli_main(argv)
    return f"$ fsmc-pin {' '.join(argv)}\n{buf.getvalue().rstrip()}\n(exit status {rc})"


def closed_form_table() -> str:
    pi = np.pi
    tl = dict(nv=2, position_limits=([-pi, -pi], [pi, pi]), velocity_limits=10.0)
    sc = dict(nv=3, position_limits=([-pi, -pi, -1], [pi, pi, 1]), velocity_limits=10.0)
    models = [
        (
            "two-link, printed b = m2 l1 lc2 sin q2 (eq. 37)",
            ClosedFormModel(
                two_link_M, two_link_N(lambda q: m2 * l1 * lc2 * np.sin(q[1])), two_link_G, **tl
            ),
        ),
        (
            "two-link, corrected b = (m2 lc2 + mp l2) l1 sin q2 (docs/paper.md)",
            ClosedFormModel(
                two_link_M,
                two_link_N(lambda q: (m2 * lc2 + mp * l2) * l1 * np.sin(q[1])),
                two_link_G,
                **tl,
            ),
        ),
        (
            "SCARA, printed C11, C12, C21 (eq. 45-47)",
            ClosedFormModel(scara_D, scara_C_printed, scara_G, **sc),
        ),
        (
            "SCARA, corrected C (Christoffel form, docs/paper.md)",
            ClosedFormModel(scara_D, scara_C_errata, scara_G, **sc),
        ),
    ]
    rows = []
    for label, model in models:
        rep = check_properties(model, samples=1000, seed=0)
        p2, p6 = rep["property_2"], rep["property_6"]
        rows.append(
            [label, f"{p2.max_error:.3g}", f"{p6.max_error:.3g}", "pass" if rep.passed else "FAIL"]
        )
    headers = [
        "closed-form model (1000 samples, seed 0)",
        "Property 2: N q' vs Euler-Lagrange",
        "Property 6: x'(M'-2N)x",
        "result",
    ]
    return format_table(headers, rows)


BLOCKS = {
    "two_link": lambda: run_cli(["check", "two_link_payload"]),
    "scara3": lambda: run_cli(["check", "scara3"]),
    "closed_form": closed_form_table,
    # The paper's gains and disturbance d = 5 sin(3t) on every joint, from
    # the bundled scenarios; velocity boxes around the speeds of its references.
    "reaching_two_link": lambda: run_cli(
        "check two_link_payload --scenario paper_two_link --velocity-limit 1".split()
    ),
    "reaching_scara3": lambda: run_cli(
        "check scara3 --scenario paper_scara --velocity-limit 3".split()
    ),
}


def main() -> int:
    text = DOC.read_text()
    for name, make in BLOCKS.items():
        pattern = re.compile(
            rf"(<!-- BEGIN {name} -->\n)(.*?)(<!-- END {name} -->)", flags=re.DOTALL
        )
        if not pattern.search(text):
            print(f"{DOC}: no block '{name}'", file=sys.stderr)
            return 2
        body = "```text\n" + make() + "\n```\n"
        text = pattern.sub(lambda m, body=body: m.group(1) + body + m.group(3), text)
    write_atomic(DOC, text)
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The results of the property checks: one :class:`PropertyResult` per check, a report, a table."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PropertyReport", "PropertyResult", "format_report"]


@dataclass
class PropertyResult:
    """The outcome of one check.

    Attributes
    ----------
    name : str
        Short identifier (``"property_1"``, ..., ``"linear_parameterization_c"``).
    title : str
        What is checked, in words.
    passed : bool or None
        None when there is nothing to decide (an assumed bound).
    value : float or None
        The headline number (a bound estimate such as k1), in ``unit``.
    unit : str
        Unit of ``value``.
    max_error : float or None
        Largest relative residual of the identity checked.
    tolerance : float or None
        Threshold on ``max_error``.
    samples : int
        Number of sampled states the check used (refinement not counted).
    summary : str
        One line for the table.
    details : dict
        Everything else (JSON-ready).
    """

    name: str
    title: str
    passed: bool | None
    value: float | None = None
    unit: str = ""
    max_error: float | None = None
    tolerance: float | None = None
    samples: int = 0
    summary: str = ""
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """A JSON-ready dict; a value that is not finite becomes None (JSON null)."""
        return {
            "name": self.name,
            "title": self.title,
            "passed": self.passed,
            "value": _jsonable(self.value),
            "unit": self.unit,
            "max_error": _jsonable(self.max_error),
            "tolerance": _jsonable(self.tolerance),
            "samples": int(self.samples),
            "summary": self.summary,
            "details": _jsonable(self.details),
        }


@dataclass
class PropertyReport:
    """All checks of one model.

    Attributes
    ----------
    model : str
        Robot or closed-form model name.
    samples : int
        Requested sample count.
    seed : int
        Seed of ``numpy.random.default_rng``.
    results : list of PropertyResult
    notes : list of str
        Sampling choices worth stating (fallback limits, norms).
    """

    model: str
    samples: int
    seed: int
    results: list[PropertyResult]
    notes: list[str]

    @property
    def passed(self) -> bool:
        """True when no check failed (checks with ``passed=None`` do not count)."""
        return all(r.passed is not False for r in self.results)

    def __getitem__(self, name: str) -> PropertyResult:
        for r in self.results:
            if r.name == name:
                return r
        raise KeyError(name)

    def __str__(self) -> str:
        return format_report(self)

    def to_dict(self) -> dict:
        """A JSON-ready dict: one object per property under ``"properties"``.

        A value that is not finite (an unbounded estimate) becomes None, JSON's
        ``null``: JSON has no Infinity or NaN.
        """
        return {
            "model": self.model,
            "samples": self.samples,
            "seed": self.seed,
            "passed": self.passed,
            "notes": list(self.notes),
            "properties": [r.to_dict() for r in self.results],
        }


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None  # JSON has no Infinity or NaN
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _sig4(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def format_report(report: PropertyReport) -> str:
    """The report as a plain-text table followed by its notes."""
    rows = []
    for r in report.results:
        result = "info" if r.passed is None else ("pass" if r.passed else "FAIL")
        rows.append(
            [
                r.name.replace("linear_parameterization", "lin_param"),
                r.summary,
                _sig4(r.max_error),
                _sig4(r.tolerance),
                r.samples,
                result,
            ]
        )
    cells = [["check", "value", "max rel. error", "tolerance", "samples", "result"]] + [
        [str(c) for c in row] for row in rows
    ]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cells[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    status = "all checks pass" if report.passed else "SOME CHECKS FAIL"
    head = f"{report.model}: {report.samples} samples, seed {report.seed}: {status}"
    out = [head, "", *lines]
    if report.notes:
        out.append("")
        out.extend(f"note: {n}" for n in report.notes)
    return "\n".join(out)

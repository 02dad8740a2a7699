"""GitHub-flavoured Markdown tables whose cells user text cannot break.

Every generator of a Markdown table in :mod:`fsmc_pin.studies` (the
reproduction's tables and report, a sweep's ``summary.md``, the tuning
reports) writes it through :func:`md_table`, which escapes each cell with
:func:`md_cell`: a ``|`` in a label, a scenario name, a claim's text or a
unit (``|e|``, ``str | None``) would otherwise end the cell, and GitHub
drops the cells past the header's count; a newline would end the row.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

__all__ = ["md_cell", "md_row", "md_table", "md_number"]

# A run of backslashes right before a pipe: each backslash is doubled so that
# the pipe's own escape is not consumed by a literal backslash (``a\|b``).
_BACKSLASHES_BEFORE_PIPE = re.compile(r"(\\*)\|")
_NEWLINE = re.compile(r"\r\n|\r|\n")


def md_cell(value) -> str:
    """``value`` as the text of one table cell.

    Parameters
    ----------
    value : object
        Any value; ``str(value)`` is written.

    Returns
    -------
    str
        The text with every ``|`` escaped as ``\\|`` (a backslash already
        before it doubled, so that it stays literal), every line break
        written as ``<br>`` and the ends stripped. GitHub renders it as the
        original text inside one cell.
    """
    text = _BACKSLASHES_BEFORE_PIPE.sub(lambda m: m.group(1) * 2 + "\\|", str(value))
    return _NEWLINE.sub("<br>", text).strip()


def md_row(cells: Iterable) -> str:
    """One table row ``| a | b |`` of the escaped ``cells`` (see :func:`md_cell`)."""
    return "| " + " | ".join(md_cell(c) for c in cells) + " |"


def md_table(headers: Sequence, rows: Iterable[Sequence]) -> str:
    """A whole table: header row, separator row, one row per item of ``rows``.

    Parameters
    ----------
    headers : sequence
        The column headers (escaped like every cell).
    rows : iterable of sequence
        The rows' cells, raw text or numbers already formatted; a row with
        fewer cells than ``headers`` (a diverged run) is padded with empty
        cells, so that every row has the header's column count.

    Returns
    -------
    str
        The table's lines joined by newlines, without a final newline.

    Raises
    ------
    ValueError
        If a row has more cells than there are headers.
    """
    n = len(headers)
    lines = [md_row(headers), "|" + "---|" * n]
    for row in rows:
        row = list(row)
        if len(row) > n:
            raise ValueError(f"table row has {len(row)} cells, the header {n}: {row!r}")
        lines.append(md_row(row + [""] * (n - len(row))))
    return "\n".join(lines)


def md_number(x) -> str:
    """A statistic for a table: 4 significant digits, ``-`` for None."""
    return "-" if x is None else f"{x:.4g}"

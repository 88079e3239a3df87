"""One table of DEM runs, map runs and measurements side by side (``galton compare``).

Reads files only: each run folder's ``summary.json`` and a measured-values TOML file.
Every value carries its 95 % interval; differences are in percent of a reference column.
"""

import csv
import io as text_io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .analysis.estimates import QUANTITIES, Estimate, symmetric, summary_estimates
from .errors import ConfigError


@dataclass(frozen=True)
class Column:
    """One source of numbers: a run folder or a measured-values file."""

    name: str
    kind: str  # "dem", "map" or "measured"
    estimates: dict = field(default_factory=dict)  # quantity -> Estimate


def run_column(folder):
    """A run folder (``galton run`` or ``galton map``) as a table column, from its summary."""
    from .io import folder_kind

    folder = Path(folder)
    path = folder / "summary.json"
    kind = folder_kind(folder) if folder.is_dir() else None
    if kind not in ("dem", "map") or not path.exists():
        raise ConfigError("RUN_DIR", str(folder), "holds no finished `galton run` or `galton map` run "
                          "(no summary.json)")
    try:
        summary = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ConfigError("RUN_DIR", str(folder), "its summary.json cannot be read; `galton analyze` rewrites it") \
            from None
    return Column(folder.name, kind, summary_estimates(summary, kind))


def measured_column(path):
    """A measured-values TOML file (see ``docs/measured-example.toml``) as a table column;
    a standard uncertainty u becomes the interval ± 1.96 u."""
    from .measured import load_measured

    info, measurements = load_measured(path)
    estimates = {m.name: symmetric(m.value, m.uncertainty or None) for m in measurements}
    return Column(info["name"] or "experiment", "measured", estimates)


def comparison(columns, reference=None):
    """The comparison table.

    Parameters
    ----------
    columns : list of Column
    reference : str, optional
        Name of the column the others are compared with (default: the measured column if
        there is one, else the first).

    Returns
    -------
    dict
        ``reference`` (its name), ``columns`` (names and kinds) and ``rows``: per quantity
        with a value in any column, its label, SI unit and, per column, ``value``, ``low``,
        ``high`` (SI; None where unknown) and ``difference_percent``, 100 (v − r) / r against
        the reference column (None where either is missing or r = 0).
    """
    names = [column.name for column in columns]
    if len(set(names)) != len(names):
        repeated = next(n for n in names if names.count(n) > 1)
        raise ConfigError("RUN_DIR", repeated, "two columns have this name; give folders with different names")
    if reference is None:
        reference = next((c.name for c in columns if c.kind == "measured"), names[0])
    if reference not in names:
        raise ConfigError("--reference", reference, f"is not a column; the columns are {', '.join(names)}")
    base = columns[names.index(reference)].estimates
    rows = []
    for quantity, (label, unit, _, _) in QUANTITIES.items():
        if not any(quantity in column.estimates for column in columns):
            continue
        cells = {column.name: cell(column.estimates.get(quantity), base.get(quantity)) for column in columns}
        rows.append({"quantity": quantity, "label": label, "unit": unit, "cells": cells})
    return {"reference": reference, "columns": [{"name": c.name, "kind": c.kind} for c in columns], "rows": rows}


def cell(estimate, against=None):
    """One table cell: ``value``, ``low``, ``high`` (SI; None where unknown) and
    ``difference_percent`` against the estimate ``against`` (None without one, or at 0)."""
    if estimate is None:
        return {"value": None, "low": None, "high": None, "difference_percent": None}
    difference = None
    if against is not None and against.value != 0:
        difference = 100.0 * (estimate.value - against.value) / against.value
    return {"value": estimate.value, "low": _finite(estimate.low), "high": _finite(estimate.high),
            "difference_percent": difference}


def _finite(value):
    return value if math.isfinite(value) else None


def format_cell(entry, quantity, with_difference=True):
    """A cell in display units: value [95 % bounds] (difference %), or — where unknown."""
    scale = QUANTITIES[quantity][3]
    if entry["value"] is None:
        return "—"
    text = f"{entry['value'] * scale:.4g}"
    if entry["low"] is not None:
        text += f" [{entry['low'] * scale:.4g}, {entry['high'] * scale:.4g}]"
    if with_difference and entry["difference_percent"] is not None:
        text += f" ({entry['difference_percent']:+.1f} %)"
    return text


def as_markdown(table):
    """The table as Markdown, in display units (cm, s), with 95 % intervals in brackets and
    the difference from the reference column in parentheses."""
    names = [c["name"] for c in table["columns"]]
    header = ["quantity", *(f"{n} (reference)" if n == table["reference"] else n for n in names)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in table["rows"]:
        label = f"{row['label']} ({QUANTITIES[row['quantity']][2]})"
        cells = [format_cell(row["cells"][n], row["quantity"], n != table["reference"]) for n in names]
        lines.append("| " + " | ".join([label, *cells]) + " |")
    return "\n".join(lines) + "\n"


def as_text(table):
    """The table for a terminal: aligned columns, display units."""
    names = [c["name"] for c in table["columns"]]
    grid = [["quantity", *(f"{n} (reference)" if n == table["reference"] else n for n in names)]]
    for row in table["rows"]:
        grid.append([f"{row['label']} ({QUANTITIES[row['quantity']][2]})",
                     *(format_cell(row["cells"][n], row["quantity"], n != table["reference"]) for n in names)])
    widths = [max(len(line[i]) for line in grid) for i in range(len(grid[0]))]
    return "\n".join("  ".join(cell.ljust(width) for cell, width in zip(line, widths)).rstrip() for line in grid)


def as_csv(table):
    """The table as CSV in SI units: per column its value, 95 % bounds and difference (%)."""
    names = [c["name"] for c in table["columns"]]
    stream = text_io.StringIO()
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(["quantity", "unit", *(f"{n}_{part}" for n in names
                                           for part in ("value", "low95", "high95", "difference_percent"))])
    for row in table["rows"]:
        values = []
        for n in names:
            cell = row["cells"][n]
            values += ["" if cell[k] is None else repr(cell[k]) for k in ("value", "low", "high", "difference_percent")]
        writer.writerow([row["quantity"], row["unit"], *values])
    return stream.getvalue()


def write_comparison(table, out):
    """Write ``comparison.json``, ``comparison.csv`` and ``comparison.md`` into ``out``."""
    from .io import write_summary, write_text_atomic

    out = Path(out)
    write_summary(table, out / "comparison.json")
    write_text_atomic(out / "comparison.csv", as_csv(table))
    write_text_atomic(out / "comparison.md", as_markdown(table))

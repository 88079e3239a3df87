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

from .errors import ConfigError

Z95 = 1.959963984540054  # two-sided 95 % point of the normal distribution

#: Table rows: quantity -> (label, SI unit, display unit, display scale).
QUANTITIES = {
    "vx": ("V_x", "m/s", "cm/s", 100.0),
    "vy": ("V_y", "m/s", "cm/s", 100.0),
    "residence_time": ("residence time", "s", "s", 1.0),
    "exit_std": ("exit σ", "m", "cm", 100.0),
    "radial_slope": ("radial slope", "m²", "cm²", 1e4),
    "D_msd": ("D by MSD", "m²/s", "cm²/s", 1e4),
    "D_vacf": ("D by VACF", "m²/s", "cm²/s", 1e4),
    "D_radial": ("D by radial method", "m²/s", "cm²/s", 1e4),
    "D_variance": ("D by exit variance", "m²/s", "cm²/s", 1e4),
    "D_msd_row": ("D by MSD, per row", "m²/row", "cm²/row", 1e4),
    "D_variance_row": ("D by exit variance, per row", "m²/row", "cm²/row", 1e4),
}


@dataclass(frozen=True)
class Estimate:
    """A value and its 95 % interval (SI); ``low`` and ``high`` are NaN where unknown."""

    value: float
    low: float = math.nan
    high: float = math.nan


@dataclass(frozen=True)
class Column:
    """One source of numbers: a run folder or a measured-values file."""

    name: str
    kind: str  # "dem", "map" or "measured"
    estimates: dict = field(default_factory=dict)  # quantity -> Estimate


def _symmetric(value, stderr):
    if value is None:
        return None
    if stderr is None or not math.isfinite(stderr):
        return Estimate(float(value))
    return Estimate(float(value), value - Z95 * stderr, value + Z95 * stderr)


def _interval(summary, key):
    value, bounds = summary.get(key), summary.get(f"{key}_ci95")
    if value is None:
        return None
    return Estimate(float(value), *map(float, bounds)) if bounds else Estimate(float(value))


def _sigma(summary, count):
    """σ with the normal-theory interval σ (1 ± z / sqrt(2 (n - 1)))."""
    sigma = summary.get("exit_std_m")
    if sigma is None or count < 2:
        return None
    return _symmetric(sigma, sigma / math.sqrt(2 * (count - 1)))


def _relative(value, reference, reference_stderr):
    """``value`` (a quantity proportional to ``reference``) with its relative error."""
    if value is None or not reference or reference_stderr is None:
        return _symmetric(value, None)
    return _symmetric(value, abs(value) * reference_stderr / abs(reference))


def summary_estimates(summary, model):
    """The table's quantities from one run's summary.json (SI), with 95 % intervals.

    DEM intervals are the summary's own (confidence intervals of the means, standard errors
    of the fits); σ's is the normal-theory one. A map run gives its D per row, and per second
    where it was analysed with a residence time.
    """
    if model == "dem":
        count = summary.get("exited", 0)
        found = {"vx": _interval(summary, "vx_mean_m_s"), "vy": _interval(summary, "vy_mean_m_s"),
                 "residence_time": _interval(summary, "residence_time_mean_s")}
    elif model == "map":
        count = summary.get("drops", 0)
        residence = summary.get("residence_time_s")
        found = {"residence_time": None if residence is None else Estimate(float(residence)),
                 "D_msd_row": _symmetric(summary.get("D_msd_m2_row"), summary.get("D_msd_stderr_m2_row")),
                 "D_variance_row": _symmetric(summary.get("D_variance_m2_row"),
                                              summary.get("D_variance_stderr_m2_row"))}
    else:
        raise ConfigError("RUN_DIR", model, "is not a DEM or map run")
    slope, slope_stderr = summary.get("radial_slope_m2"), summary.get("radial_slope_stderr_m2")
    found.update({
        "exit_std": _sigma(summary, count),
        "radial_slope": _symmetric(slope, slope_stderr),
        "D_msd": _symmetric(summary.get("D_msd_m2_s"), summary.get("D_msd_stderr_m2_s")) if model == "dem" else
        _relative(summary.get("D_msd_m2_s"), summary.get("D_msd_m2_row"), summary.get("D_msd_stderr_m2_row")),
        "D_vacf": _symmetric(summary.get("D_vacf_m2_s"), summary.get("D_vacf_stderr_m2_s")),
        "D_radial": _relative(summary.get("D_radial_m2_s"), slope, slope_stderr),
        "D_variance": _symmetric(summary.get("D_variance_m2_s"), summary.get("D_variance_stderr_m2_s")),
    })
    return {name: estimate for name, estimate in found.items() if estimate is not None}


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
    estimates = {m.name: _symmetric(m.value, m.uncertainty or None) for m in measurements}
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

"""The HTML report (``galton report``): one self-contained file a person can read.

Reads the files runs and studies wrote (summary.json, figures, study JSON), never runs a
simulation. Figures are embedded as PNG data; there is no script and no network access.
"""

import base64
import datetime
import html
import json
import os
from importlib.resources import files
from pathlib import Path
from string import Template

from . import __version__
from .compare import QUANTITIES, Column, cell, comparison, format_cell, summary_estimates
from .errors import ConfigError
from .io import folder_kind, write_text_atomic

#: What each figure a galton command writes shows.
CAPTIONS = {
    "trajectory.png": "The path of drop 0 through the pins (the board's pins drawn to scale).",
    "exit_histogram.png": "Exit positions from the release line: the histogram (one bin per pin of the last row "
                          "unless a bin width was chosen) and the Gaussian of the same mean and σ.",
    "msd.png": "Mean squared horizontal displacement against time (rows for the map), with the straight-line fit "
               "over the fit window; its slope is 2D.",
    "vacf.png": "Velocity autocorrelation of v_x against lag and its running Green-Kubo integral; D is the integral "
                "up to the marked cutoff.",
    "radial.png": "Radial method: each drop's squared exit distance r² against ln(N₀ / (N₀ − N)) in order of r; the "
                  "fitted slope is the radial dispersion.",
    "sweep.png": "The c sweep of the map: exit σ and radial slope against the kick amplitude c (top) and the "
                 "fraction of drops in each regime (bottom); the dashed line marks the diffusive bound.",
    "sensitivity.png": "Sensitivity of each observable to each varied parameter, with 95 % intervals "
                       "(Morris μ* and σ, or Sobol' S1 and ST).",
    "calibration.png": "The DEM calibration's posterior (corner plot): each parameter's marginal with its 68 % and "
                       "95 % credible intervals, each pair's joint samples, the trials coloured by wave and the "
                       "estimate.",
    "prediction.png": "What the calibration predicts: each quantity's predictive median with 68 % and 95 % "
                      "intervals (and the measurement where given), and the exit histogram's 95 % band.",
    "height.png": "Dispersion per unit height σ²/H against board height with 95 % intervals; a diffusive "
                  "transport keeps it constant.",
    "convergence.png": "σ, D and residence time against the number of drops in nested subsets, with bootstrap "
                       "95 % bands.",
    "ergodicity.png": "Time-origin-averaged MSD of single trajectories against the ensemble MSD from release; "
                      "equal slopes mean the motion is ergodic.",
    "map_calibration.png": "The map's mismatch with the target against c; shaded windows match within the "
                           "target's interval, the chosen c is marked.",
}

KIND_TITLES = {"dem": "DEM run", "map": "Map run", "sweep": "c sweep", "sensitivity": "Sensitivity study",
               "calibration": "DEM calibration", "comparison": "Comparison", "height": "Height study",
               "convergence": "Convergence study", "map-calibration": "Map calibration",
               "prediction": "Predictions of a calibration"}


def build_report(folders, title="galton report", base=None):
    """The report's HTML text for run and study folders.

    Parameters
    ----------
    folders : list of Path
        Folders written by galton commands (runs, sweeps, studies, comparisons), in order.
    title : str
    base : Path, optional
        The folder the report will be in: a run's viewer (``galton view``) is linked relative
        to it (default: by absolute path).

    Returns
    -------
    str
        A whole HTML document with every figure embedded.
    """
    sections, runs = [], []
    for number, folder in enumerate(map(Path, folders), start=1):
        kind = folder_kind(folder) if folder.is_dir() else None
        if kind not in KIND_TITLES:
            raise ConfigError("RUN_DIR", str(folder), "holds no galton run or study")
        anchor = f"part-{number}"
        heading = f"{KIND_TITLES[kind]}: {folder.name}"
        body, column = _section(folder, kind)
        viewer = folder / "viewer.html"
        if viewer.is_file():
            target = os.path.relpath(viewer.resolve(), Path(base).resolve()) if base is not None else viewer.resolve().as_uri()
            body = (f'<p>The drops, to play, scrub and pick in the browser: <a href="{html.escape(str(target))}">'
                    f"{html.escape(folder.name)}/viewer.html</a> (galton view).</p>\n") + body
        if column is not None:
            runs.append(column)
        sections.append((anchor, heading, body))
    if len(runs) > 1:
        sections.append(("comparison", "Comparison of the runs", _comparison_html(comparison(runs))))
    contents = "\n".join(f'<li><a href="#{a}">{html.escape(h)}</a></li>' for a, h, _ in sections)
    body = "\n".join(f'<section id="{a}"><h2>{html.escape(h)}</h2>\n{b}</section>' for a, h, b in sections)
    meta = (f"Written by galton {__version__} on {datetime.date.today().isoformat()} from "
            f"{len(folders)} folder{'s' if len(folders) != 1 else ''}. SI quantities are shown in cm and s; "
            "brackets hold 95 % intervals.")
    template = Template(files("galton").joinpath("templates/report.html").read_text())
    return template.substitute(title=html.escape(title), meta=html.escape(meta), contents=contents, body=body)


def write_report(folders, path, title="galton report"):
    """Write the report of ``folders`` to ``path`` (atomically)."""
    write_text_atomic(path, build_report(folders, title, base=Path(path).parent))


def _section(folder, kind):
    """(HTML of one folder's section, its comparison column or None)."""
    summary = _json(folder, {"dem": "summary.json", "map": "summary.json", "sweep": "summary.json",
                             "sensitivity": "sensitivity.json", "calibration": "calibration.json",
                             "comparison": "comparison.json", "height": "height.json",
                             "convergence": "convergence.json", "map-calibration": "map_calibration.json",
                             "prediction": "prediction.json"}[kind])
    parts, column = [], None
    if kind in ("dem", "map"):
        column = Column(folder.name, kind, summary_estimates(summary, kind))
        parts.append(_run_facts(summary, kind))
        parts.append(_estimates_table(column))
        if summary.get("skipped"):
            parts.append("<p class='note'>Not computed: " + "; ".join(
                f"{html.escape(k)}: {html.escape(str(v))}" for k, v in summary["skipped"].items()) + "</p>")
    elif kind == "comparison":
        parts.append(_comparison_html(summary))
    else:
        parts.append(_study_facts(summary, kind))
    parts.append(_figures(folder))
    config = _config_text(folder) if kind in ("dem", "map") else None
    if config:
        parts.append(f"<details><summary>Configuration (TOML)</summary><pre>{html.escape(config)}</pre></details>")
    return "\n".join(p for p in parts if p), column


def _json(folder, name):
    path = folder / name
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError("RUN_DIR", str(folder), f"holds no {name}: the command that made it did not finish") \
            from None
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ConfigError("RUN_DIR", str(folder), f"its {name} cannot be read") from None


def _run_facts(summary, kind):
    facts = [f"{summary.get('drops')} drops", f"seed {summary.get('seed')}"]
    if kind == "dem":
        facts.append(f"{summary.get('exited')} exited before the time limit")
        if summary.get("wall_time_s"):
            facts.append(f"simulated in {summary['wall_time_s']:.3g} s")
    else:
        facts.append(f"{summary.get('rows')} rows, c = {summary.get('c_m', 0) * 100:.4g} cm")
        fractions = summary.get("regime_fraction", {})
        facts.append("regimes: " + ", ".join(f"{k} {v:.3f}" for k, v in fractions.items()))
    return "<p>" + html.escape("; ".join(facts)) + ".</p>"


def _estimates_table(column):
    rows = "".join(f"<tr><td>{html.escape(QUANTITIES[q][0])} ({QUANTITIES[q][2]})</td>"
                   f"<td class='number'>{html.escape(format_cell(cell(e), q, False))}</td></tr>"
                   for q, e in column.estimates.items())
    return f"<table><tr><th>quantity</th><th>value [95 % interval]</th></tr>{rows}</table>"


def _comparison_html(table):
    names = [c["name"] for c in table["columns"]]
    head = "".join(f"<th>{html.escape(n)}{' (reference)' if n == table['reference'] else ''}</th>" for n in names)
    rows = []
    for row in table["rows"]:
        cells = "".join(f"<td class='number'>{html.escape(format_cell(row['cells'][n], row['quantity'], n != table['reference']))}</td>"
                        for n in names)
        rows.append(f"<tr><td>{html.escape(row['label'])} ({QUANTITIES[row['quantity']][2]})</td>{cells}</tr>")
    return (f"<table><tr><th>quantity</th>{head}</tr>{''.join(rows)}</table>"
            f"<p class='meta'>Differences in percent against {html.escape(table['reference'])}; "
            "95 % intervals in brackets.</p>")


def _study_facts(summary, kind):
    """The headline numbers of a study, as a definition table of its scalar entries."""
    shown = {k: v for k, v in summary.items() if isinstance(v, (int, float, str, bool)) and v is not None}
    prose = {k: v for k, v in shown.items() if isinstance(v, str) and len(v) > 60}  # a sentence, not a cell
    rows = "".join(f"<tr><td>{html.escape(k)}</td><td class='number'>{html.escape(_plain(v))}</td></tr>"
                   for k, v in shown.items() if k not in prose)
    extra = "".join(f"<p>{html.escape(k)}: {html.escape(v)}</p>" for k, v in prose.items())
    if kind == "sensitivity":
        extra += "".join(f"<p>{html.escape(o)}: {html.escape(' > '.join(e['ranking']))}</p>"
                        for o, e in summary.get("indices", {}).items())
    elif kind == "calibration":
        extra += "".join(f"<p>{html.escape(k)} = {v:.4g} (95 % {summary['intervals_95'][k]['low']:.4g} to "
                        f"{summary['intervals_95'][k]['high']:.4g})</p>" for k, v in summary.get("best", {}).items())
        extra += "".join(f"<p>{html.escape(d['text'])}</p>" for d in summary.get("directions", []))
    elif kind == "prediction":
        verdicts = summary.get("measured") or {}
        extra += "".join(
            f"<p>{html.escape(name)}: {e['median']:.4g} (95 % {e['low95']:.4g} to {e['high95']:.4g})"
            + (f"; measured {verdicts[name]['measured']:.4g}, z = {verdicts[name]['z']:+.2f}" if name in verdicts
               else "") + "</p>"
            for name, e in summary.get("quantities", {}).items() if e.get("median") is not None)
    return f"<table><tr><th>entry (SI units)</th><th>value</th></tr>{rows}</table>{extra}"


def _plain(value):
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _figures(folder):
    shown = []
    order = list(CAPTIONS)
    for path in sorted(folder.glob("*.png"), key=lambda p: (order.index(p.name) if p.name in order else len(order),
                                                            p.name)):
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        caption = CAPTIONS.get(path.name, path.stem.replace("_", " "))
        shown.append(f"<figure><img src='data:image/png;base64,{data}' alt='{html.escape(caption)}'>"
                     f"<figcaption><b>{html.escape(path.name)}</b>: {html.escape(caption)}</figcaption></figure>")
    return "\n".join(shown)


def _config_text(folder):
    try:
        import zarr

        return zarr.open_group(str(folder / "ensemble.zarr"), mode="r").attrs.get("config_toml")
    except Exception:  # the section still shows the numbers and figures
        return None

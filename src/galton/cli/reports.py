"""Tables and pages from finished folders: ``galton compare`` and ``galton report``."""

from pathlib import Path

from ..errors import ConfigError
from .common import locked_folder


def add_commands(commands):
    """Add this group's subcommands to ``commands`` (argparse subparsers)."""
    p = commands.add_parser("compare", help="one table of DEM runs, map runs and measured values",
                            description="Put the numbers of finished runs (DEM or map, read from each RUN_DIR's "
                            "summary.json) and of measured values side by side: V_x, V_y, residence time, exit σ, "
                            "radial slope and D by each route (MSD, VACF, radial, exit variance), each with its "
                            "95 %% interval, and the difference in percent from the reference column. Map runs "
                            "give D per row, and per second when analysed with --residence-time. Prints the "
                            "table and writes comparison.csv (SI), comparison.md and comparison.json into --out.")
    p.add_argument("run_dir", metavar="RUN_DIR", nargs="+", help="folders written by `galton run` or `galton map`")
    p.add_argument("--experiment", metavar="MEASURED.toml", help="measured values with units and uncertainties "
                   "(see docs/measured-example.toml)")
    p.add_argument("--reference", metavar="NAME", help="the column to compare against (a folder's name or the "
                   "measured file's name; default the measured values, else the first run)")
    p.add_argument("--out", default="out/compare", help="output folder (default out/compare)")
    p.set_defaults(func=cmd_compare)

    p = commands.add_parser("report", help="one self-contained HTML report of runs and studies",
                            description="Write one HTML file (figures embedded, no network, no scripts) with "
                            "each folder's numbers (with 95 %% intervals), figures with captions and "
                            "configuration, each study's results, and a comparison table of the runs. Reads the "
                            "folders' files; runs nothing.")
    p.add_argument("folders", metavar="FOLDER", nargs="+", help="folders written by galton run, map, study, "
                   "calibrate or compare")
    p.add_argument("--out", default="report.html", help="the HTML file to write (default report.html)")
    p.add_argument("--title", default="galton report", help="the report's title")
    p.set_defaults(func=cmd_report)


def cmd_compare(args):
    from ..compare import as_text, comparison, measured_column, run_column, write_comparison

    columns = [run_column(folder) for folder in args.run_dir]
    if args.experiment:
        columns.append(measured_column(args.experiment))
    table = comparison(columns, args.reference)
    with locked_folder(args.out, "comparison") as out:
        write_comparison(table, out)
    print(as_text(table))
    print(f"95 % intervals in brackets; differences against {table['reference']}; wrote {out}")
    return 0


def cmd_report(args):
    from ..html_report import build_report
    from ..io import write_text_atomic

    folders = [Path(folder) for folder in args.folders]
    out = Path(args.out)
    text = build_report(folders, args.title, base=out.parent)
    if out.is_dir():
        raise ConfigError("--out", str(out), "is a folder; give the report's file name, e.g. report.html")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, text)
    print(f"report of {len(folders)} folders: wrote {out} ({len(text) / 1e6:.2g} MB, self-contained)")
    return 0

"""The ``pour`` command: many balls at once through the board into its bins."""

import sys

from ..choices import DEVICES
from .common import add_source, config_source, load_config, locked_folder, overrides_of


def add_commands(commands):
    """Add this group's subcommands to ``commands`` (argparse subparsers)."""
    p = commands.add_parser("pour", help="pour many balls at once through the board into bins",
                            description="Pour N balls, one after another over the centre line, through the board "
                            "into bins with dividers under the last row, every ball colliding with the board, the "
                            "bins and the others (the same contact laws as `galton run`; ball-ball material in "
                            "[balls], the pour's settings in [pour]). Writes into --out: pour.zarr (every ball's "
                            "position every pour.frame_interval, and per ball its release, exit, residence time, "
                            "bin), summary.json, bins.csv (counts beside the binomial and the Gaussian), balls.csv "
                            "and pour.png. Stops when every ball is at rest, when the board clogs (no ball leaving "
                            "for pour.clog_time while balls remain) or at pour.time_limit. Ctrl-C saves the whole "
                            "state; --resume completes the pour, the same as an unbroken one.")
    add_source(p)
    p.add_argument("--balls", type=int, help="balls to pour (overrides pour.balls; default 500)")
    p.add_argument("--feed-rate", metavar="RATE", help="balls released per second, e.g. 20/s (overrides pour.feed_rate)")
    p.add_argument("--seed", type=int, help="random seed of the releases (overrides dem.seed)")
    p.add_argument("--device", choices=DEVICES, help="gpu: an NVIDIA GPU, one thread per ball, every ball stepped "
                   "(pip install galton[gpu]); overrides dem.device")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="a config override, e.g. pour.bin_height=10cm or balls.restitution=0.9 (repeat)")
    p.add_argument("--out", help="output folder (default out/pour-NAME)")
    p.add_argument("--resume", action="store_true", help="complete an interrupted pour in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_pour)


def cmd_pour(args):
    """Run a pour and write its outputs; returns the exit status."""
    overrides = overrides_of(args.set)
    for key, value in (("pour.balls", args.balls), ("pour.feed_rate", args.feed_rate), ("dem.seed", args.seed),
                       ("dem.device", args.device)):
        if value is not None:
            overrides[key] = value
    config = load_config(config_source(args), overrides)
    if config.dem.device == "gpu":
        from ..resources import check_gpu

        check_gpu("dem.device")
    with locked_folder(args.out or f"out/pour-{config.name}", "pour") as out:
        from ..dem.pour import PourInterrupted, run_pour

        print(f"pour: {config.pour.balls} balls at {config.pour.feed_rate:g}/s on {config.name}, "
              f"dt = {config.dem.time_step:.3g} s; writing {out}")
        try:
            ds = run_pour(config, out, resume=args.resume, progress=not args.no_progress)
        except PourInterrupted as exc:
            sys.stderr.write(f"galton: {exc}\n")
            return 130
        from ..report import write_pour_outputs

        summary = write_pour_outputs(ds, out)
    print(f"pour: {summary['outcome']} at t = {summary['end_time_s']:.1f} s; {summary['in_bins']} of "
          f"{summary['balls']} balls in the bins, exit σ = {summary['exit_sigma_m'] * 100:.2f} cm, residence "
          f"{summary['residence_mean_s']:.2f} s, fed at {summary['feed_rate_realised_per_s']:.1f}/s; "
          f"{summary['wall_time_s']:.0f} s; wrote {out}")
    return 0

"""The ``galton`` command: parses, loads and wires; it computes nothing itself.

One module per command group; each imports what its commands use when they run, so that
``galton --help`` and ``galton CMD --help`` load no numerical library."""

import sys

from .. import __version__
from ..errors import ConfigError, cut_short_by_ctrl_c
from . import calibration, pour, reports, runs, studies, visuals
from .common import Parser


def build_parser():
    """The whole command line: every group's subcommands."""
    parser = Parser(prog="galton", description="Simulate particles falling through a lattice of pins "
                    "(a Galton board) by DEM or by a nonlinear map, and measure how they spread.")
    parser.add_argument("--version", action="version", version=f"galton {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in (runs, pour, visuals, studies, calibration, reports):
        group.add_commands(commands)
    return parser


def _read_stores_in_this_thread():
    """Lazy arrays are computed in the calling thread (Zarr still decodes chunks
    concurrently): `galton analyze` of 1500 DEM histories took 49 s so against 65 s with
    dask's thread pool here, and that pool once deadlocked with Zarr's event loop. Named by
    its function, not as "synchronous": for a name, dask first imports dask.distributed to
    look for a client (0.24 s)."""
    import dask
    import dask.local

    dask.config.set(scheduler=dask.local.get_sync)


def main(argv=None):
    """Entry point: run a subcommand; bad input prints one line and returns 2."""
    try:
        args = build_parser().parse_args(argv)
        _read_stores_in_this_thread()
        return args.func(args)
    except ConfigError as exc:
        sys.stderr.write(f"galton: error: {exc}\n")
        return 2
    except OSError as exc:  # a folder that cannot be written, a disk that is full: the user's to fix
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"galton: error: {where}{exc.strerror or exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("galton: interrupted\n")
        return 130
    except Exception as exc:
        if not cut_short_by_ctrl_c(exc):
            raise
        sys.stderr.write("galton: interrupted\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())

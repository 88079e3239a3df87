"""Watching a finished run: ``galton animate`` (video, GIF, ParaView time series) and
``galton view`` (an interactive page in the browser)."""

import sys
from pathlib import Path

from ..errors import ConfigError
from .common import open_run, to_si

#: What ``galton animate`` writes, by the output's suffix.
ANIMATION_SUFFIXES = (".mp4", ".gif", ".webp", ".pvd")


def add_commands(commands):
    """Add this group's subcommands to ``commands`` (argparse subparsers)."""
    p = commands.add_parser("animate", help="a video of the board filling: MP4, GIF, WebP or a ParaView time series",
                            description="Animate a finished run: the board to scale, --drops drops released "
                            "--stagger apart so that it looks poured, each moving as it was simulated (DEM: "
                            "its sampled history; map: row by row), the exit histogram filling in under the board, "
                            "a clock. A folder of `galton pour` plays the pour itself: every ball at its own "
                            "release, colliding, coming to rest in the bins under the board. The file name chooses "
                            "the format: .mp4 (H.264), .gif, .webp, or .pvd (a ParaView time series: one .vtu of the "
                            "balls per --step). Written whole or not at all.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `galton run`, `galton map` (with "
                   "trajectories) or `galton pour`")
    p.add_argument("--out", help="the file to write (default RUN_DIR/animation.mp4)")
    p.add_argument("--drops", type=int, help="drops shown (the run's first; default 200; a pour: every ball)")
    p.add_argument("--stagger", help="time between releases: DEM a time (default 0.05s), map rows (default 0.1)")
    p.add_argument("--speed", type=float, help="simulated time per second of video: DEM seconds (default 1, real "
                   "time; 0.25 is slowed 4x), map rows (default 20)")
    p.add_argument("--fps", type=float, help="frames per second (default 30; GIF and WebP 15)")
    p.add_argument("--size", default=None, metavar="WxH", help="frame size in pixels (default 1280x720; GIF and "
                   "WebP 640x360)")
    p.add_argument("--duration", type=float, help="seconds of video (default: until the last drop is out, plus 1 s)")
    p.add_argument("--step", help=".pvd: time between steps: DEM a time (default 0.02s), map rows (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_animate)

    p = commands.add_parser("view", help="an interactive page of the run's drops, to open in a browser",
                            description="Write one self-contained HTML file (no network, no server) that plays "
                            "the run's drops over the board on a canvas: play, pause, scrub, speed, click a drop "
                            "to follow it and see its path, the exit histogram building. Trajectories are "
                            "downsampled to what a screen shows (--drops drops, DEM 60 samples per simulated "
                            "second). A pour's folder plays its balls from their own release times, all at "
                            "once, into its bins. `galton report` links a folder's viewer.html.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `galton run`, `galton map` or "
                   "`galton pour`")
    p.add_argument("--out", help="the HTML file (default RUN_DIR/viewer.html)")
    p.add_argument("--drops", type=int, default=1500, help="drops in the page (default 1500)")
    p.add_argument("--stagger", help="time between releases: DEM a time (default 0.05s), map rows (default 0.1)")
    p.set_defaults(func=cmd_view)


def _run_and_board(folder):
    from ..config import config_from_toml

    ds = open_run(folder)
    return ds, config_from_toml(ds.attrs["config_toml"]).board


def _time_option(key, text, dem, default_dem, default_map):
    """A time option: DEM a quantity with a unit (s); map a number of rows."""
    if text is None:
        return default_dem if dem else default_map
    if dem:
        return to_si(key, text, "time")
    try:
        return float(text)
    except ValueError:
        raise ConfigError(key, text, "for a map run, give a number of rows") from None


def _size(text, suffix):
    if text is None:
        return (1280, 720) if suffix in (".mp4", ".pvd") else (640, 360)
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise ConfigError("--size", text, "write WIDTHxHEIGHT in pixels, e.g. 1280x720") from None
    if not (64 <= width <= 7680 and 64 <= height <= 4320) or width % 2 or height % 2:
        raise ConfigError("--size", text, "need even sizes from 64x64 to 7680x4320")
    return width, height


def cmd_animate(args):
    folder = Path(args.run_dir)
    out = Path(args.out or folder / "animation.mp4")
    suffix = out.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise ConfigError("--out", str(out), f"the suffix chooses the format: one of {', '.join(ANIMATION_SUFFIXES)}")
    if args.drops is not None and args.drops < 1:
        raise ConfigError("--drops", args.drops, "must be positive")
    if not out.parent.exists():
        raise ConfigError("--out", str(out), "its folder does not exist")
    size = _size(args.size, suffix)
    fps = args.fps if args.fps is not None else (30.0 if suffix in (".mp4", ".pvd") else 15.0)
    if (folder / "pour.zarr").exists():
        return _animate_pour(args, folder, out, suffix, size, fps)
    args.drops = 200 if args.drops is None else args.drops
    ds, board = _run_and_board(folder)
    dem = ds.attrs["model"] == "dem"
    stagger = _time_option("--stagger", args.stagger, dem, 0.05, 0.1)
    from ..animation import Renderer, schedule, tracks_of, write_time_series, write_video

    tracks = tracks_of(ds, board, args.drops)
    speed = args.speed if args.speed is not None else (1.0 if dem else 20.0)
    plan = schedule(tracks, stagger, speed, fps, args.duration)
    if suffix == ".pvd":
        step = _time_option("--step", args.step, dem, 0.02, 1.0)
        if step <= 0:
            raise ConfigError("--step", args.step, "must be positive")
        count = write_time_series(tracks, plan, board, out, step)
        print(f"{len(tracks.lengths)} drops in {count} time steps: wrote {out} (open it in ParaView and press play)")
        return 0
    title = f"{ds.attrs.get('config_name', '')}: {'DEM' if dem else 'map'}"
    renderer = Renderer(board, tracks, plan, size, title)
    frames = write_video(renderer, out, progress=not args.no_progress)
    print(f"{len(tracks.lengths)} drops, {frames} frames ({frames / fps:.1f} s at {fps:g} fps, {size[0]}x{size[1]}): "
          f"wrote {out}")
    return 0


def _finished_pour(folder, balls):
    """(dataset, board, :class:`Tracks` of its first ``balls`` balls, their release times
    (s), its bins as (edges, floor y, divider top y, divider thickness) (m)) of the finished
    pour in ``folder``."""
    import numpy as np

    from ..animation import tracks_of_pour
    from ..config import config_from_toml
    from ..dem.pour import open_pour

    ds = open_pour(folder / "pour.zarr")
    if "outcome" not in ds.attrs:
        raise ConfigError("RUN_DIR", str(folder), "the pour is not finished: complete it with `galton pour --resume`")
    board = config_from_toml(ds.attrs["config_toml"]).board
    tracks, release = tracks_of_pour(ds, balls or ds.sizes["ball_id"])
    bins = (np.asarray(ds.attrs["bin_edges_m"]), ds.attrs["bin_floor_m"], ds.attrs["divider_top_m"],
            ds.attrs["divider_thickness_m"])
    return ds, board, tracks, release, bins


def _animate_pour(args, folder, out, suffix, size, fps):
    """`galton animate` of a pour's folder: its frames, every ball from its own release."""
    from ..animation import Renderer, schedule, write_time_series, write_video

    ds, board, tracks, release, bins = _finished_pour(folder, args.drops)
    plan = schedule(tracks, 0.0, args.speed or 1.0, fps, args.duration, release=release)
    if suffix == ".pvd":
        step = _time_option("--step", args.step, True, ds.attrs["frame_interval_s"], 1.0)
        count = write_time_series(tracks, plan, board, out, step)
        print(f"{len(tracks.lengths)} balls in {count} time steps: wrote {out} (open it in ParaView and press play)")
        return 0
    renderer = Renderer(board, tracks, plan, size, f"{ds.attrs.get('config_name', '')}: pour", bins=bins)
    frames = write_video(renderer, out, progress=not args.no_progress)
    print(f"{len(tracks.lengths)} balls, {frames} frames ({frames / fps:.1f} s at {fps:g} fps, {size[0]}x{size[1]}): "
          f"wrote {out}")
    return 0


def cmd_view(args):
    folder = Path(args.run_dir)
    out = Path(args.out or folder / "viewer.html")
    if out.suffix.lower() != ".html":
        raise ConfigError("--out", str(out), "the viewer is an HTML file: end the name in .html")
    if args.drops < 1:
        raise ConfigError("--drops", args.drops, "must be positive")
    from ..io import write_text_atomic
    from ..viewer import viewer_page

    if (folder / "pour.zarr").exists():
        if args.stagger is not None:
            raise ConfigError("--stagger", args.stagger, "a pour's balls keep their own release times")
        ds, board, tracks, release, bins = _finished_pour(folder, args.drops)
        text = viewer_page(board, tracks, 0.0, title=f"{ds.attrs.get('config_name', '')}: pour ({folder.name})",
                           pour=(release, *bins))
        what = "balls"
    else:
        ds, board = _run_and_board(folder)
        dem = ds.attrs["model"] == "dem"
        stagger = _time_option("--stagger", args.stagger, dem, 0.05, 0.1)
        from ..animation import tracks_of

        tracks = tracks_of(ds, board, args.drops)
        text = viewer_page(board, tracks, stagger, title=f"{ds.attrs.get('config_name', '')} ({folder.name})")
        what = "drops"
    write_text_atomic(out, text)
    print(f"{len(tracks.lengths)} {what}: wrote {out} ({len(text) / 1e6:.2g} MB, self-contained; open it in a "
          "browser)", file=sys.stdout)
    return 0

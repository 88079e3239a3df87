"""Animations of a finished run: the board to scale, drops released in turn so that it looks
poured, the exit histogram filling in under it, a clock.

The frames are drawn straight into an RGB array: a background (pins, walls, axis) drawn once
by matplotlib, then per frame the balls stamped by a Numba function and the histogram's bars
filled, so a frame costs about a millisecond and the encoder sets the pace. MP4 (H.264) is
written by the ffmpeg that imageio-ffmpeg brings, GIF and WebP by Pillow; the format
follows the file name, and the file appears whole or not at all.

Positions come from :class:`Tracks`: a DEM run's sampled histories (x, y against time) or a
map run's row-by-row positions (x against row, one row per unit of time), which
:func:`galton.viewer` and the ParaView time series (:func:`write_time_series`) use too.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from .errors import ConfigError

#: Output formats by file suffix.
VIDEO_FORMATS = (".mp4", ".gif", ".webp")
#: Colours (RGB) of the frame.
BACKGROUND, PIN, WALL, BALL, BAR, TEXT = (250, 250, 247), (120, 120, 120), (60, 60, 60), (200, 40, 40), \
    (70, 110, 180), (20, 20, 20)


@dataclass(frozen=True)
class Tracks:
    """Paths of chosen drops on a common clock.

    Attributes
    ----------
    x, y : ndarray, shape (drops, samples)
        Board coordinates (m), NaN after each drop's end.
    interval : float
        Time between samples (s for DEM runs; rows for map runs).
    lengths : ndarray of int, shape (drops,)
        Samples of each drop.
    exit_x : ndarray, shape (drops,)
        Where each leaves the board (m, board coordinates), NaN if it never left.
    time_unit : str
        "s" or "row".
    """

    x: np.ndarray
    y: np.ndarray
    interval: float
    lengths: np.ndarray
    exit_x: np.ndarray
    time_unit: str
    exit_time: np.ndarray = None  # each one's time of leaving the board, from its start (default: its end)

    @property
    def durations(self):
        """Each drop's time on the board (``interval`` units)."""
        return (self.lengths - 1) * self.interval

    def at(self, times):
        """Positions at each drop's own time ``times`` (shape (drops,); NaN before its start
        or after its end), linearly interpolated between samples: (x, y)."""
        index = np.asarray(times, dtype=float) / self.interval
        # a time on a sample (to rounding) is that sample, the last one included
        index = np.where(np.abs(index - np.rint(index)) < 1e-9, np.rint(index), index)
        inside = (index >= 0) & (index <= self.lengths - 1)
        low = np.clip(np.floor(np.where(inside, index, 0)).astype(np.int64), 0, self.x.shape[1] - 1)
        high = np.minimum(low + 1, self.lengths - 1)
        fraction = np.where(inside, index, 0) - low
        rows = np.arange(len(low))
        x = self.x[rows, low] + fraction * (self.x[rows, high] - self.x[rows, low])
        y = self.y[rows, low] + fraction * (self.y[rows, high] - self.y[rows, low])
        return np.where(inside, x, np.nan), np.where(inside, y, np.nan)


def tracks_of(ds, board, drops):
    """:class:`Tracks` of the first ``drops`` drops of a DEM or map ensemble (DEM: those with
    histories; map: a run with trajectories)."""
    size = int(ds.sizes["drop_id"])
    count = min(int(drops), size)
    if ds.attrs["model"] == "dem":
        if "x" not in ds:
            raise ConfigError("RUN_DIR", None, "this DEM run kept no histories to animate")
        lengths = ds.n_samples.values[:count].astype(np.int64)
        part = ds[["x", "y"]].isel(drop_id=slice(0, count), sample=slice(0, max(int(lengths.max()), 1))).load()
        exited = ds.exited.values[:count].astype(bool)
        exit_x = np.where(exited, ds.exit_x.values[:count] + board.centre_x, np.nan)
        return Tracks(part.x.values.astype(float), part.y.values.astype(float), float(ds.attrs["sample_interval_s"]),
                      lengths, exit_x, "s")
    if "trajectory" not in ds:
        raise ConfigError("RUN_DIR", None, "this map run kept no trajectories (run it with --trajectories yes)")
    path = np.column_stack([ds.release_x.values[:count, None], ds.trajectory.values[:count]]) + board.centre_x
    y = np.broadcast_to(np.concatenate([[board.contact_distance], board.row_y()]), path.shape).copy()
    lengths = np.full(count, path.shape[1], dtype=np.int64)
    return Tracks(path, y, 1.0, lengths, path[:, -1].copy(), "row")


def tracks_of_pour(ds, balls):
    """:class:`Tracks` of the first ``balls`` balls of a pour (:func:`galton.dem.pour.open_pour`):
    each from its release frame to the pour's end (a ball at rest in a bin stays drawn), and
    the release times (s) to play them at."""
    count = min(int(balls), int(ds.sizes["ball_id"]))
    release = ds.release_time.values[:count]
    interval = float(ds.attrs["frame_interval_s"])
    frames = int(ds.sizes["frame"])
    first = np.where(np.isfinite(release), np.ceil(release / interval - 1e-9), frames).astype(np.int64)
    x_all, y_all = ds.x.values[:, :count].astype(float), ds.y.values[:, :count].astype(float)
    lengths = np.maximum(frames - first, 0)
    x = np.full((count, max(int(lengths.max(initial=0)), 1)), np.nan)
    y = np.full_like(x, np.nan)
    for i in range(count):
        x[i, :lengths[i]] = x_all[first[i]:, i]
        y[i, :lengths[i]] = y_all[first[i]:, i]
    exit_time = ds.exit_time.values[:count] - first * interval
    exit_x = ds.exit_x.values[:count] + ds.attrs["centre_x_m"]
    return Tracks(x, y, interval, lengths, exit_x, "s", np.where(np.isfinite(exit_time), exit_time, np.inf)), \
        first * interval


@dataclass(frozen=True)
class Schedule:
    """When each drop enters, and how simulated time maps to the video's.

    Attributes
    ----------
    release : ndarray, shape (drops,)
        Simulated time each drop starts (s, or rows), ``stagger`` apart.
    speed : float
        Simulated time per second of video.
    fps : float
        Frames per second.
    frames : int
    """

    release: np.ndarray
    speed: float
    fps: float
    frames: int

    def simulated_time(self, frame):
        """The simulated time (s, or rows) that frame ``frame`` shows."""
        return frame * self.speed / self.fps


def schedule(tracks, stagger, speed, fps, duration=None, max_frames=20_000, release=None):
    """Releases ``stagger`` apart (or at the times ``release``, s: a pour's); enough frames
    for the last drop to leave (plus a second), or ``duration`` seconds of video. Refuses
    (ConfigError) a video longer than ``max_frames`` frames."""
    for key, value in (("--stagger", stagger), ("--speed", speed), ("--fps", fps)):
        if not np.isfinite(value) or value < 0 or (value == 0 and key != "--stagger"):
            raise ConfigError(key, value, "must be a positive number" + (" or 0" if key == "--stagger" else ""))
    release = np.arange(len(tracks.lengths)) * float(stagger) if release is None else np.asarray(release, float)
    end = float(np.max(release + tracks.durations, initial=0.0))
    seconds = end / speed + 1.0 if duration is None else float(duration)
    frames = int(np.ceil(seconds * fps)) + 1
    if frames > max_frames:
        raise ConfigError("--duration" if duration is not None else "--speed", duration or speed,
                          f"{frames} frames; at most {max_frames} (raise --speed or shorten --duration)")
    return Schedule(release, float(speed), float(fps), frames)


@dataclass(frozen=True)
class Layout:
    """Where the board and its histogram sit in the frame (pixels), and its scale."""

    width: int
    height: int
    scale: float  # pixels per metre
    left: float  # pixel x of board x = 0
    top: float  # pixel y of board y = top_y
    top_y: float  # board y at the top of the drawing (m)
    bins: np.ndarray  # histogram bin edges (board x, m)
    histogram_top: int  # pixel rows of the histogram band
    histogram_bottom: int

    def pixels(self, x, y):
        """Board coordinates (m) to pixel coordinates (column, row), float."""
        return self.left + x * self.scale, self.top + (self.top_y - y) * self.scale


def layout(board, size, release_height=0.0, bins=None):
    """Fit the board (from a little above the release to its exit line) and a histogram band
    under it into a frame of ``size`` = (width, height) pixels; one bin per pin pitch, centred
    on the last row's pins, as the slots under a real board. A pour's ``bins`` (edges (m),
    floor y (m)) are drawn to scale under the board instead of the band."""
    width, height = size
    band = int(0.22 * height) if bins is None else 0
    top_y = board.contact_distance + release_height + 2 * board.particle_diameter
    span_y = top_y + (board.height + board.contact_distance if bins is None else -bins[1])
    text = max(170, int(0.22 * width))  # the clock's column, right of the board
    scale = min((height - band - 30) / span_y, (width - text - 20) / board.width)
    left = 0.5 * (width - text - board.width * scale) + 10
    top = 15.0
    histogram_top = int(top + span_y * scale) + 8
    if bins is not None:
        return Layout(width, height, scale, left, top, top_y, np.asarray(bins[0]), int(top + span_y * scale),
                      int(top + span_y * scale))
    return Layout(width, height, scale, left, top, top_y, board.slot_edges(), histogram_top, height - 22)


def slot_of(edges, x):
    """The slot (bin index) of each exit ``x`` (m) between ``edges``; -1 for none (NaN: never
    left, or beyond the edges)."""
    index = np.searchsorted(edges, np.nan_to_num(np.asarray(x, dtype=float), nan=-np.inf)) - 1
    return np.where((index >= 0) & (index < len(edges) - 1), index, -1)


def background(board, frame_layout, dividers=None):
    """The frame's still part (pins, walls, the slots' dividers) as an RGB array
    (height, width, 3), drawn once (by :func:`galton.plot.still_image`); a pour's
    ``dividers`` ((x (m), their top y (m), their thickness (m))) to scale down to its floor."""
    from .plot import still_image

    lay = frame_layout
    pins = board.pin_positions()
    px, py = lay.pixels(pins[:, 1], pins[:, 2])
    radius = max(0.5 * board.pin_diameter * lay.scale, 0.8)
    wall_x, _ = lay.pixels(np.array([0.0, board.width]), np.zeros(2))
    _, y_top = lay.pixels(0.0, lay.top_y)
    bottom = lay.histogram_bottom
    lines = [(x, y_top, x, bottom, 1.5) for x in wall_x] + [(wall_x[0], bottom, wall_x[1], bottom, 1.0)]
    bin_x, _ = lay.pixels(lay.bins, np.zeros(len(lay.bins)))
    inside = (bin_x > wall_x[0]) & (bin_x < wall_x[1])
    if dividers is None:
        lines += [(x, bottom - 6, x, bottom, 0.6) for x in bin_x[inside]]
    else:
        _, top = lay.pixels(0.0, dividers[1])
        lines += [(x, top, x, bottom, max(dividers[2] * lay.scale, 0.8)) for x in bin_x[inside]]
    return still_image((lay.width, lay.height), np.column_stack([px, py]), radius, lines, BACKGROUND, PIN, WALL)


@njit(cache=True)
def stamp_discs(image, columns, rows, radius, colour):
    """Fill a disc of ``radius`` pixels in ``colour`` at each (column, row) of ``image``
    (height, width, 3) uint8, in place; NaN positions are skipped."""
    height, width = image.shape[0], image.shape[1]
    reach = int(np.ceil(radius))
    for k in range(columns.shape[0]):
        cx, cy = columns[k], rows[k]
        if not (np.isfinite(cx) and np.isfinite(cy)):
            continue
        for row in range(max(int(cy) - reach, 0), min(int(cy) + reach + 2, height)):
            for column in range(max(int(cx) - reach, 0), min(int(cx) + reach + 2, width)):
                if (column + 0.5 - cx) ** 2 + (row + 0.5 - cy) ** 2 <= radius * radius:
                    image[row, column, 0] = colour[0]
                    image[row, column, 1] = colour[1]
                    image[row, column, 2] = colour[2]


class Renderer:
    """Frames of one animation: ``frame(k)`` is the RGB array (height, width, 3) of frame k."""

    def __init__(self, board, tracks, plan, size=(1280, 720), title="", bins=None):
        """``bins``: a pour's (edges (m), floor y, divider top y, divider thickness (m)), drawn
        to scale under the board, where its balls come to rest (no histogram band)."""
        self.board, self.tracks, self.plan = board, tracks, plan
        start = tracks.y[:, 0]
        release_height = float(np.nanmax(start) - board.contact_distance) if len(start) else 0.0
        self.pour = bins is not None
        self.layout = layout(board, size, max(release_height, 0.0), None if bins is None else (bins[0], bins[1]))
        self.still = background(board, self.layout, None if bins is None else (bins[0], bins[2], bins[3]))
        self.ball_radius = max(0.5 * board.particle_diameter * self.layout.scale, 2.2)  # a disc, not a cross
        self.exit_bin = slot_of(self.layout.bins, tracks.exit_x)
        self.exit_time = plan.release + (tracks.durations if tracks.exit_time is None else tracks.exit_time)
        self.last_time = float(np.max(plan.release + tracks.durations, initial=0.0))
        self.title = title
        self._font = None
        # The bars' scale: the tallest bin of the final histogram fills the band.
        self.tallest = max(int(self.counts(np.inf).max(initial=0)), 1)

    def counts(self, t):
        """Drops in each bin by simulated time ``t``."""
        bins = self.exit_bin[self.exit_time <= t]
        return np.bincount(bins[bins >= 0], minlength=len(self.layout.bins) - 1)

    def frame(self, k):
        """Frame ``k`` as an RGB uint8 array."""
        t = self.plan.simulated_time(k)
        image = self.still.copy()
        # a pour's balls stay where they came to rest after its last frame
        shown = min(t, self.last_time) if self.pour else t
        x, y = self.tracks.at(shown - self.plan.release)
        columns, rows = self.layout.pixels(x, y)
        stamp_discs(image, columns, rows, self.ball_radius, np.array(BALL, dtype=np.uint8))
        if not self.pour:  # a pour's bins fill with its balls
            self._draw_histogram(image, self.counts(t))
        self._draw_text(image, t)
        return image

    def _draw_histogram(self, image, counts):
        lay = self.layout
        top, bottom = lay.histogram_top, lay.histogram_bottom
        edges, _ = lay.pixels(lay.bins, np.zeros(len(lay.bins)))
        for b, count in enumerate(counts):
            if count == 0:
                continue
            left, right = int(round(edges[b])) + 1, int(round(edges[b + 1]))
            rise = int(round((bottom - top - 4) * count / self.tallest))
            image[max(bottom - rise, top):bottom, max(left, 0):max(right, 0)] = BAR

    def _draw_text(self, image, t):
        from PIL import Image, ImageDraw, ImageFont

        if self._font is None:
            self._font = ImageFont.load_default(size=max(12, self.layout.height // 36))
        unit = "s" if self.tracks.time_unit == "s" else "rows"
        left = int(self.layout.left + self.board.width * self.layout.scale) + 20
        done = int(np.sum(self.exit_time <= t))
        on_board = int(np.sum((self.plan.release <= t) & (self.exit_time > t)))
        lines = [self.title, f"t = {t:6.2f} {unit}", f"on the board: {on_board}", f"out: {done} of {len(self.exit_time)}"]
        patch_width = max(self.layout.width - left - 10, 10)
        patch = Image.new("RGB", (patch_width, 6 * self._font.size), BACKGROUND)
        ImageDraw.Draw(patch).multiline_text((0, 0), "\n".join(line for line in lines if line), fill=TEXT,
                                             font=self._font)
        image[20:20 + patch.height, left:left + patch.width] = np.asarray(patch)


def write_video(renderer, path, progress=True):
    """Write every frame of ``renderer`` to ``path`` (.mp4: H.264 through imageio-ffmpeg's
    ffmpeg; .gif, .webp: Pillow), whole or not at all; returns the frame count."""
    from tqdm import tqdm

    from .io import atomic_output

    path = Path(path)
    suffix = path.suffix.lower()
    frames = range(renderer.plan.frames)
    bar = tqdm(frames, unit="frame", desc="frames", disable=not progress, dynamic_ncols=True)
    with atomic_output(path) as temporary:
        if suffix == ".mp4":
            import imageio_ffmpeg

            size = (renderer.layout.width, renderer.layout.height)
            writer = imageio_ffmpeg.write_frames(str(temporary), size, fps=renderer.plan.fps, codec="libx264",
                                                 pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None,
                                                 bitrate=None, macro_block_size=8,
                                                 output_params=["-preset", "veryfast", "-crf", "23"])
            writer.send(None)
            try:
                for k in bar:
                    writer.send(renderer.frame(k))
            finally:
                writer.close()
        else:
            from PIL import Image

            palette = _shared_palette(renderer) if suffix == ".gif" else None
            images = (Image.fromarray(renderer.frame(k)) for k in bar)
            if palette is not None:  # one palette: Pillow then stores only what changed from frame to frame
                images = (image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images)
            first = next(images)
            first.save(temporary, format="GIF" if suffix == ".gif" else "WEBP", save_all=True, append_images=images,
                       duration=int(round(1000 / renderer.plan.fps)), loop=0, **({"optimize": False} if suffix == ".gif"
                                                                                    else {"quality": 80}))
    bar.close()
    return renderer.plan.frames


def _shared_palette(renderer):
    """A GIF palette of the frame's colours: the still background's (pins, text's edges)
    and the balls' and bars'."""
    from PIL import Image

    swatches = np.zeros((8, renderer.layout.width, 3), dtype=np.uint8)
    for k, colour in enumerate((BALL, BAR, TEXT, BACKGROUND)):
        swatches[2 * k:2 * k + 2] = colour
    return Image.fromarray(np.concatenate([renderer.frame(0), swatches])).quantize(colors=64)


def write_time_series(tracks, plan, board, path, step):
    """A ParaView time series: ``path`` (.pvd) listing one .vtu file per time ``step`` (in
    ``tracks.interval`` units) in the folder ``<name>_frames`` beside it, each with the balls
    on the board then as points (point data ``drop``) and, in the first, the pins. Returns
    the number of time steps. ParaView plays the .pvd."""
    import meshio

    from .io import atomic_output, write_text_atomic

    path = Path(path)
    folder = path.with_name(path.stem + "_frames")
    end = float(np.max(plan.release + tracks.durations, initial=0.0))
    times = np.arange(0.0, end + step, step)
    if len(times) > 20_000:
        raise ConfigError("--step", step, f"{len(times)} time steps; at most 20000")
    entries = []
    z = 0.5 * board.plate_gap
    with atomic_output(folder) as frames:  # the frames' folder appears whole, then the list of them
        frames.mkdir()
        for k, t in enumerate(times):
            x, y = tracks.at(t - plan.release)
            on = np.isfinite(x)
            points = np.column_stack([x[on], y[on], np.full(on.sum(), z)])
            mesh = meshio.Mesh(points, [("vertex", np.arange(len(points)).reshape(-1, 1))],
                               point_data={"drop": np.flatnonzero(on).astype(np.int32)})
            name = f"{path.stem}_{k:05d}.vtu"
            meshio.write(frames / name, mesh, file_format="vtu", binary=True, compression="zlib")
            entries.append(f'    <DataSet timestep="{t:.6g}" part="0" file="{folder.name}/{name}"/>')
    write_text_atomic(path, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                      + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    return len(times)

"""An interactive page of a run's drops or a pour's balls: one self-contained HTML file
(templates/viewer.html), the board and the drops on a canvas, played in the browser with no
network and no server.

Each drop's path is resampled to what a screen shows (DEM: :data:`SAMPLES_PER_SECOND` per
simulated second; map: every row) and stored as 16-bit integers of 0.05 mm, base64 in
the page: 1500 eight-second DEM drops take about 4 MB.
"""

import base64
import json
from importlib import resources

import numpy as np

from .animation import slot_of

#: Samples per simulated second kept of a DEM drop's path (the screen's frame rate).
SAMPLES_PER_SECOND = 60
#: The page's length unit: positions are integers of this many metres.
QUANTUM = 5e-5


def _int16(values):
    """Positions (m) as base64 of little-endian int16 multiples of :data:`QUANTUM`."""
    scaled = np.rint(np.nan_to_num(np.asarray(values, dtype=float)) / QUANTUM)
    if np.any(np.abs(scaled) > 32767):
        raise ValueError("a position lies beyond the viewer's ±1.6 m range")
    return base64.b64encode(scaled.astype("<i2").tobytes()).decode("ascii")


def page_data(board, tracks, stagger, pour=None):
    """What the page draws, as a JSON-ready dict: the board (pins, walls, exit line, bins) and
    each drop's resampled path, release time and exit (times in the tracks' unit).

    ``pour``: a pour's ``(release, edges, floor_y, top_y, thickness)`` (release times (s),
    bin edges, the bins' floor and the dividers' top y, their thickness (m)), for the tracks
    of :func:`galton.animation.tracks_of_pour`: each ball is played from its own release and
    stays where it came to rest, in bins drawn to scale; its path is kept up to the frame it
    stopped moving on (by a quantum)."""
    if tracks.time_unit == "s":
        step = 1.0 / SAMPLES_PER_SECOND
        stride = max(int(round(step / tracks.interval)), 1)
    else:
        stride = 1
    interval = tracks.interval * stride
    paths_x, paths_y, counts = [], [], []
    for drop in range(len(tracks.lengths)):
        last = int(tracks.lengths[drop]) - 1
        if pour is not None and last > 0:  # a ball at rest: its last moving frame is enough
            x, y = tracks.x[drop, :last + 1], tracks.y[drop, :last + 1]
            moved = np.flatnonzero((np.abs(x - x[-1]) > 0.5 * QUANTUM) | (np.abs(y - y[-1]) > 0.5 * QUANTUM))
            last = int(moved[-1]) + 1 if len(moved) else 0
        index = np.unique(np.append(np.arange(0, last + 1, stride), last))  # the end kept exactly
        paths_x.append(tracks.x[drop, index])
        paths_y.append(tracks.y[drop, index])
        counts.append(len(index))
    durations = tracks.durations
    pins = board.pin_positions()
    edges = board.slot_edges()
    data = {
        "quantum_m": QUANTUM, "time_unit": tracks.time_unit, "interval": interval,
        "width_m": board.width, "exit_y_m": -board.height - board.contact_distance,
        "top_y_m": float(np.nanmax(tracks.y[:, 0])) + board.particle_diameter if len(tracks.lengths) else 0.01,
        "ball_diameter_m": board.particle_diameter, "pin_diameter_m": board.pin_diameter,
        "pins": _int16(pins[:, 1:].ravel()),
        "bins_m": edges.tolist(), "exit_slot": slot_of(edges, tracks.exit_x).tolist(),
        "stagger": float(stagger), "counts": counts, "durations": [float(d) for d in durations],
        "exit_x_m": [None if not np.isfinite(x) else float(x) for x in tracks.exit_x],
        "paths": _int16(np.concatenate([np.column_stack([x, y]).ravel() for x, y in zip(paths_x, paths_y)])
                        if counts else np.zeros(0)),
        "pour": None,
    }
    if pour is not None:
        release, pour_edges, floor_y, top_y, thickness = pour
        release = np.asarray(release, dtype=float)
        data["pour"] = {"release": release.tolist(), "dividers_m": [float(x) for x in pour_edges[1:-1]],
                        "floor_y_m": float(floor_y), "divider_top_m": float(top_y), "thickness_m": float(thickness),
                        "end_s": float(np.max(release + durations)) if len(release) else 1.0}
    return data


def viewer_page(board, tracks, stagger, title="galton", pour=None):
    """The viewer's HTML text, self-contained (the template with the data inlined); ``pour``
    as for :func:`page_data`."""
    template = resources.files("galton").joinpath("templates/viewer.html").read_text()
    data = json.dumps(page_data(board, tracks, stagger, pour), separators=(",", ":"))
    title = title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return template.replace("__TITLE__", title).replace("__DATA__", data)

"""What a pour shows: the bins as they fill beside the binomial and the Gaussian, the flux out
of the board, residence times, and whether the board clogged.

Every function takes the dataset :func:`galton.dem.pour.run_pour` returns (or
:func:`galton.dem.pour.open_pour` reopens); lengths in m, times in s.
"""

import numpy as np
from scipy import stats


def bin_edges_of(ds):
    """The bins' edges (m from the centre line): the walls and the dividers."""
    return np.asarray(ds.attrs["bin_edges_m"]) - ds.attrs["centre_x_m"]


def bin_counts(ds):
    """Balls at rest in each bin at the end (int array, one per bin)."""
    edges = bin_edges_of(ds)
    bins = ds["bin"].values
    return np.bincount(bins[bins >= 0], minlength=len(edges) - 1)


def binomial_counts(ds, balls=None):
    """The ideal board's counts: each of the ``rows`` rows sends a ball half a pitch left or
    right with probability 1/2, so it leaves at ``(2K - rows) p / 2`` from the centre pin's
    line, K ~ Binomial(rows, 1/2); a position on a divider is shared by the bins either side."""
    edges = bin_edges_of(ds)
    rows, pitch = int(ds.attrs["rows"]), ds.attrs["pin_pitch_m"]
    balls = int(np.sum(bin_counts(ds))) if balls is None else balls
    k = np.arange(rows + 1)
    x = (k - 0.5 * rows) * pitch
    weight = stats.binom.pmf(k, rows, 0.5)
    counts = np.zeros(len(edges) - 1)
    for position, w in zip(x, weight):
        inside = np.searchsorted(edges, position, side="right") - 1
        on_edge = np.isclose(edges, position, atol=1e-9 * pitch)
        if on_edge.any():
            index = int(np.argmax(on_edge))
            for neighbour in (index - 1, index):
                if 0 <= neighbour < len(counts):
                    counts[neighbour] += 0.5 * w
        elif 0 <= inside < len(counts):
            counts[inside] += w
    return balls * counts / max(counts.sum(), 1e-300)


def gaussian_counts(ds, balls=None):
    """Counts of a Gaussian with the exits' own mean and σ, integrated over each bin."""
    edges = bin_edges_of(ds)
    exits = ds["exit_x"].values
    exits = exits[np.isfinite(exits)]
    balls = int(np.sum(bin_counts(ds))) if balls is None else balls
    if len(exits) < 2:
        return np.zeros(len(edges) - 1)
    return balls * np.diff(stats.norm.cdf(edges, exits.mean(), exits.std(ddof=1)))


def filling(ds, every=1):
    """Balls in each bin, frame by frame: (frames, bins) int array, with the frames' times.

    A ball is in a bin once its centre is below the dividers' tops and between two of them."""
    edges = bin_edges_of(ds) + ds.attrs["centre_x_m"]
    top = ds.attrs["divider_top_m"]
    xs, ys = ds["x"].values[::every], ds["y"].values[::every]  # read once, not per frame
    counts = np.zeros((len(xs), len(edges) - 1), dtype=np.int64)
    for row, (x, y) in enumerate(zip(xs, ys)):
        inside = np.isfinite(y) & (y < top)
        index = np.clip(np.searchsorted(edges, x[inside]) - 1, 0, len(edges) - 2)
        counts[row] = np.bincount(index, minlength=len(edges) - 1)
    return np.asarray(ds["time"].values[::every]), counts


def flux(ds, window=1.0):
    """Balls leaving the board per second, in windows of ``window`` s: (window centres, rates)."""
    exits = ds["exit_time"].values
    exits = exits[np.isfinite(exits)]
    end = max(float(ds.attrs["end_time_s"]), window)
    edges = np.arange(0.0, end + window, window)
    counts, _ = np.histogram(exits, edges)
    return 0.5 * (edges[1:] + edges[:-1]), counts / window


def feed_rate_realised(ds):
    """Balls released per second, over the feeding (1/s): below the set rate when the outlet
    was blocked by the balls before."""
    released = np.sort(ds["release_time"].values[np.isfinite(ds["release_time"].values)])
    if len(released) < 2 or released[-1] <= released[0]:
        return float("nan")
    return (len(released) - 1) / (released[-1] - released[0])


def pour_summary(ds):
    """A pour's headline numbers, as a flat dict (SI units)."""
    exits = ds["exit_x"].values
    left = np.isfinite(exits)
    residence = ds["residence_time"].values[left]
    counts = bin_counts(ds)
    gaussian = gaussian_counts(ds)
    fit = gaussian > 5
    chi2 = float(np.sum((counts[fit] - gaussian[fit]) ** 2 / gaussian[fit])) if fit.any() else float("nan")
    dof = max(int(fit.sum()) - 3, 1)
    released = np.isfinite(ds["release_time"].values)
    return {
        "balls": int(ds.sizes["ball_id"]), "released": int(released.sum()), "exited": int(left.sum()),
        "in_bins": int(counts.sum()), "outcome": ds.attrs["outcome"], "end_time_s": float(ds.attrs["end_time_s"]),
        "feed_rate_set_per_s": float(ds.attrs["feed_rate_per_s"]),
        "feed_rate_realised_per_s": feed_rate_realised(ds),
        "exit_mean_m": float(exits[left].mean()) if left.any() else float("nan"),
        "exit_sigma_m": float(exits[left].std(ddof=1)) if left.sum() > 1 else float("nan"),
        "residence_mean_s": float(residence.mean()) if left.any() else float("nan"),
        "residence_sem_s": float(residence.std(ddof=1) / np.sqrt(left.sum())) if left.sum() > 1 else float("nan"),
        "ball_contacts_mean": float(ds["ball_contacts"].values[released].mean()) if released.any() else 0.0,
        "bins_chi2_gaussian": chi2, "bins_chi2_dof": dof,
        "bins_gaussian_p": float(stats.chi2.sf(chi2, dof)) if np.isfinite(chi2) else float("nan"),
        "wall_time_s": float(ds.attrs["wall_time_s"]),
    }

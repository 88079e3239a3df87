"""Board geometry: the pin lattice, plates, walls and the tilted gravity.

Coordinates (SI, metres): x across the board (side walls at x = 0 and x = width), y along
the board pointing up-board, z normal to the back plate (back plate at z = 0, cover plate at
z = plate_gap). Row n (n = 0 is the top row, the first one a drop meets) lies at
y = -n * row_spacing. The centre line x = width / 2 carries a pin of row 0, so a drop
released on it meets a pin head-on and its small random offset picks the side.

Triangular lattice: row n has pins at x = centre + (k + (n mod 2) / 2) * pin_pitch.
Rectangular lattice: no offset. Only pins with 0 <= x <= width exist.
"""

from dataclasses import dataclass, replace

import numpy as np

from .errors import ConfigError
from .resources import check_memory

#: Memory a pin costs in its table and the exports made of it (bytes).
BYTES_PER_PIN = 256

STANDARD_GRAVITY = 9.80665  # m/s^2
LATTICES = ("triangular", "rectangular")
#: Pin shapes: cylinders from plate to plate (the NJIT board), or spheres (studs, or the
#: frozen spheres a general DEM code such as LIGGGHTS uses for pins) centred at ``pin_z``.
PIN_SHAPES = ("cylinder", "sphere")


@dataclass(frozen=True)
class Board:
    """A Galton board. All lengths in metres, the angle in radians.

    Attributes
    ----------
    row_spacing : float
        Vertical distance between rows, ``s`` (m).
    pin_pitch : float
        Distance between neighbouring pins of one row, ``p`` (m); ``2 s`` on the reference board.
    pin_diameter : float
        Pin (cylinder) diameter ``d_p`` (m).
    particle_diameter : float
        Sphere diameter ``d_b`` (m).
    rows : int
        Number of pin rows.
    width : float
        Distance between the side walls (m).
    plate_gap : float
        Distance between back and cover plate (m).
    angle : float
        Board angle from the horizontal, θ (rad); π/2 is a vertical board.
    lattice : str
        ``"triangular"`` (staggered rows) or ``"rectangular"``.
    pin_shape : str
        One of :data:`PIN_SHAPES`.
    pin_z : float
        Height of spherical pins' centres above the back plate (m); mid-gap when not given.
    wall_pins : bool
        Half pins on the side walls, as real boards have: in each row whose outermost pin
        would stand within R + a of a wall (a pocket a ball can rest in, or a gap it cannot
        pass; see :func:`wall_pockets`), that pin is moved onto the wall, a half pin centred
        on the wall's plane.
    """

    row_spacing: float
    pin_pitch: float
    pin_diameter: float
    particle_diameter: float
    rows: int
    width: float
    plate_gap: float
    angle: float
    lattice: str = "triangular"
    pin_shape: str = "cylinder"
    pin_z: float = None
    wall_pins: bool = False

    def __post_init__(self):
        if self.pin_z is None:
            object.__setattr__(self, "pin_z", 0.5 * self.plate_gap)
        validate_board(self)

    @property
    def contact_distance(self):
        """``a = (d_p + d_b) / 2``: centre distance at which sphere and pin touch (m)."""
        return 0.5 * (self.pin_diameter + self.particle_diameter)

    @property
    def height(self):
        """Distance from the first to the last row, ``(rows - 1) s`` (m)."""
        return (self.rows - 1) * self.row_spacing

    @property
    def centre_x(self):
        """x of the centre line, where drops are released (m)."""
        return 0.5 * self.width

    @property
    def row_offset(self):
        """Shift of odd rows as a fraction of the pitch: 1/2 (triangular) or 0."""
        return 0.5 if self.lattice == "triangular" else 0.0

    def row_y(self, rows=None):
        """y of the given row indices (default: every row), ``-n s`` (m)."""
        rows = np.arange(self.rows) if rows is None else np.asarray(rows)
        return -rows * self.row_spacing

    def gravity(self, g=STANDARD_GRAVITY):
        """Gravity in board coordinates, ``g (0, -sin θ, -cos θ)`` (m/s²), shape (3,); exactly
        0 across the plates at θ = 90° (floating point leaves cos(π/2) = 6e-17, which would
        press a ball on the back plate by a sub-femtometre overlap at every step)."""
        normal = np.cos(self.angle)
        return g * np.array([0.0, -np.sin(self.angle), 0.0 if abs(normal) < 1e-12 else -normal])

    def in_plane_gravity(self, g=STANDARD_GRAVITY):
        """``g∥ = g sin θ`` (m/s²): the part of gravity that drives the fall."""
        return g * np.sin(self.angle)

    def row_pin_range(self, parity):
        """Lowest and highest index k of the lattice pins of a row of this parity (0 even,
        1 odd), at x = centre + (k + parity × offset) p; without the pins moved onto the
        walls (see :meth:`wall_pin_sides`)."""
        k_low, k_high = self._lattice_range(parity)
        left, right = self.wall_pin_sides(parity)
        return k_low + left, k_high - right

    def _lattice_range(self, parity):
        shift = parity * self.row_offset
        k_low = int(np.ceil(-self.centre_x / self.pin_pitch - shift - 1e-9))
        k_high = int(np.floor((self.width - self.centre_x) / self.pin_pitch - shift + 1e-9))
        return k_low, k_high

    def wall_pin_sides(self, parity):
        """(left, right): whether the rows of this parity have a half pin on that wall."""
        if not self.wall_pins:
            return False, False
        k_low, k_high = self._lattice_range(parity)
        shift = parity * self.row_offset
        near = 0.5 * self.particle_diameter + self.contact_distance
        left = self.centre_x + (k_low + shift) * self.pin_pitch
        right = self.width - self.centre_x - (k_high + shift) * self.pin_pitch
        return bool(left < near), bool(right < near)

    def pin_count(self):
        """Number of pins on the board, half pins on the walls included (computed without
        listing them)."""
        per_row = [high - low + 1 + sum(self.wall_pin_sides(parity))
                   for parity, (low, high) in enumerate((self.row_pin_range(0), self.row_pin_range(1)))]
        return per_row[0] * ((self.rows + 1) // 2) + per_row[1] * (self.rows // 2)

    def slot_edges(self):
        """Edges (x, m) of the slots under the last row, one pin pitch wide and centred on its
        pins, as the bins of a real board, spanning the board."""
        shift = ((self.rows - 1) % 2) * self.row_offset * self.pin_pitch
        first = self.centre_x + shift - 0.5 * self.pin_pitch
        first -= np.ceil(first / self.pin_pitch) * self.pin_pitch
        return np.arange(first, self.width + self.pin_pitch, self.pin_pitch)

    def pin_positions(self):
        """Centres of all pins, the half pins on the walls (at x = 0 and x = width) included.

        Returns
        -------
        ndarray, shape (n_pins, 3)
            Columns: row index, x (m), y (m).
        """
        blocks = []
        for parity in (0, 1):
            k_low, k_high = self.row_pin_range(parity)
            row_index = np.arange(parity, self.rows, 2)
            k = np.arange(k_low, k_high + 1)
            rr, kk = np.meshgrid(row_index, k, indexing="ij")
            x = self.centre_x + (kk + parity * self.row_offset) * self.pin_pitch
            blocks.append(np.column_stack([rr.ravel(), x.ravel(), self.row_y(rr.ravel())]))
            for on_wall, wall_x in zip(self.wall_pin_sides(parity), (0.0, self.width)):
                if on_wall:
                    blocks.append(np.column_stack([row_index, np.full(len(row_index), wall_x),
                                                   self.row_y(row_index)]))
        pins = np.concatenate(blocks)
        return pins[np.lexsort((pins[:, 1], pins[:, 0]))]


def wall_pockets(board):
    """Where a side wall and the outermost pins of a row form a pocket a ball can rest in.

    A ball touching a wall has its centre a radius R from it. An outermost pin whose centre
    stands d from the wall, with R < d < R + a, holds it: the ball rests on the pin's wall
    side, the pin pushes it towards the wall and the wall pushes back, and the gap between
    pin and wall, d - d_p / 2, is narrower than the ball. (With d <= R the ball rolls off the
    pin away from the wall; with d >= R + a it falls through the gap.)

    Returns
    -------
    list of dict
        One per (wall, row parity) that forms a pocket: ``wall`` ("left"/"right"),
        ``parity`` (0 even rows, 1 odd), ``distance`` d and ``gap`` (m).
    """
    radius = 0.5 * board.particle_diameter
    found = []
    for parity in (0, 1) if board.rows > 1 else (0,):
        k_low, k_high = board.row_pin_range(parity)
        if k_high < k_low:
            continue
        for wall, x in (("left", board.centre_x + (k_low + parity * board.row_offset) * board.pin_pitch),
                        ("right", board.width - board.centre_x
                         - (k_high + parity * board.row_offset) * board.pin_pitch)):
            if radius < x < radius + board.contact_distance:
                found.append({"wall": wall, "parity": parity, "distance": float(x),
                              "gap": float(x - 0.5 * board.pin_diameter)})
    return found


def pocket_free_width(board, step=1e-5):
    """The board width nearest ``board.width`` (m, within one pin pitch, to ``step``) at
    which no wall pocket forms (see :func:`wall_pockets`), or None."""
    for n in range(1, int(board.pin_pitch / step) + 1):
        for width in (board.width + n * step, board.width - n * step):
            trial = replace(board, width=width)
            if width > board.particle_diameter and not wall_pockets(trial):
                return float(width)
    return None


def validate_board(board):
    """Refuse a board that cannot be built or that a particle cannot pass through.

    Raises
    ------
    ConfigError
        Naming the key, the value and the reason.
    """
    for key in ("row_spacing", "pin_pitch", "pin_diameter", "particle_diameter", "width", "plate_gap"):
        value = getattr(board, key)
        if not np.isfinite(value) or value <= 0:
            raise ConfigError(f"board.{key}", _metres(value), "must be a positive length")
    if int(board.rows) != board.rows or board.rows < 1:
        raise ConfigError("board.rows", board.rows, "must be a positive whole number")
    if board.lattice not in LATTICES:
        raise ConfigError("board.lattice", board.lattice, f"must be one of {', '.join(LATTICES)}")
    if board.pin_shape not in PIN_SHAPES:
        raise ConfigError("board.pin_shape", board.pin_shape, f"must be one of {', '.join(PIN_SHAPES)}")
    if board.pin_shape == "sphere" and not (np.isfinite(board.pin_z) and 0 <= board.pin_z <= board.plate_gap):
        raise ConfigError("board.pin_z", f"{board.pin_z:g} m",
                          f"spherical pins' centres must lie between the plates, 0 to {board.plate_gap:g} m")
    if not 0 < board.angle <= np.pi / 2 + 1e-12:
        raise ConfigError("board.angle", f"{np.degrees(board.angle):g} deg", "must be in (0, 90] deg")
    d_b = board.particle_diameter
    in_row_gap = board.pin_pitch - board.pin_diameter
    if in_row_gap <= d_b:
        raise ConfigError(
            "board.pin_pitch", _metres(board.pin_pitch),
            f"the gap between pins of a row is {in_row_gap * 1e3:.4g} mm, "
            f"{(d_b - in_row_gap) * 1e3:.4g} mm narrower than the particle ({d_b * 1e3:.4g} mm)",
        )
    if board.lattice == "triangular":
        diagonal_gap = np.hypot(0.5 * board.pin_pitch, board.row_spacing) - board.pin_diameter
        if diagonal_gap <= d_b:
            raise ConfigError(
                "board.row_spacing", _metres(board.row_spacing),
                f"the diagonal gap between pins of neighbouring rows is {diagonal_gap * 1e3:.4g} mm, "
                f"{(d_b - diagonal_gap) * 1e3:.4g} mm narrower than the particle ({d_b * 1e3:.4g} mm)",
            )
    contact = 0.5 * (board.pin_diameter + d_b)
    if board.lattice == "rectangular" and board.row_spacing <= board.pin_diameter:
        raise ConfigError("board.row_spacing", _metres(board.row_spacing),
                          f"the pins of neighbouring rows overlap (pin diameter {board.pin_diameter * 1e3:.4g} mm)")
    if board.row_spacing < contact:
        # A ball between rows n and n + 1 is at least s from the pins of rows n - 1 and n + 2,
        # so the kernel's two candidates suffice exactly when s >= a.
        raise ConfigError("board.row_spacing", _metres(board.row_spacing),
                          f"below the contact distance a = (d_p + d_b) / 2 = {contact * 1e3:.4g} mm: a ball between "
                          "two rows could touch a pin of a third, which the kernel does not look for; use a row "
                          f"spacing of at least {contact * 1e3:.4g} mm")
    if board.plate_gap <= d_b:
        raise ConfigError(
            "board.plate_gap", _metres(board.plate_gap),
            f"the plates are {board.plate_gap * 1e3:.4g} mm apart, no wider than the particle ({d_b * 1e3:.4g} mm)",
        )
    if board.width <= d_b:
        raise ConfigError("board.width", _metres(board.width), "the board is no wider than the particle")
    # The pin table and what is made of it (figures, the VTK file) take about this much a pin.
    per_row = board.width / board.pin_pitch
    key, value = ("board.width", _metres(board.width)) if per_row > board.rows else ("board.rows", board.rows)
    check_memory(key, value, BYTES_PER_PIN * board.pin_count())


def _metres(value):
    return f"{value:.6g} m"


def board_attrs(board):
    """The board facts analyses need, as flat dataset attributes (SI, unit-suffixed names)."""
    return {
        "rows": int(board.rows), "lattice": board.lattice, "height_m": board.height,
        "width_m": board.width, "centre_x_m": board.centre_x, "row_spacing_m": board.row_spacing,
        "pin_pitch_m": board.pin_pitch, "pin_diameter_m": board.pin_diameter,
        "particle_diameter_m": board.particle_diameter, "contact_distance_m": board.contact_distance,
        "plate_gap_m": board.plate_gap, "angle_deg": float(np.degrees(board.angle)),
        "in_plane_gravity_m_s2": float(board.in_plane_gravity()), "row_offset": board.row_offset,
        "pin_shape": board.pin_shape, "pin_z_m": board.pin_z, "wall_pins": int(board.wall_pins),
    }

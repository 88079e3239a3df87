"""Cross-check galton's DEM against LIGGGHTS, an independent DEM code, on the same board.

Run by hand: ``python benchmarks/peer/liggghts.py [--preset njit-90 --preset njit-70]
[--drops 2000] [--law latching-spring | --law hertz-mindlin]`` (installs Debian's
``liggghts`` package if it is missing; needs root for that). For each preset it writes a
LIGGGHTS case from the galton config, runs the same drops (the same release states, from
galton's random streams) in both codes, and prints side by side residence time, V_y, exit σ
and D = σ²/(2 t̄) with 95 % intervals, and the wall time per simulated ball-second. Before
any ensemble it compares single impacts: e against the impact speed, and the tangential
restitution β against ψ = u/v_n over the whole curve, on a pin and on the back plate.

The board is the same in both codes:

- ``--pins spheres`` (the default): LIGGGHTS builds obstacles from particles, so the pins
  are spheres of the pin's diameter in both codes (galton's ``board.pin_shape = "sphere"``),
  centred in the plane the ball rides in (mid-gap at 90°, z = R on a tilted board), frozen
  in LIGGGHTS (never integrated, 10⁶ times the ball's density, so that a contact's reduced
  mass is the ball's). This is the exact cross-check.
- ``--pins cylinders``: galton's cylinders against a LIGGGHTS mesh wall (ASCII VTK, double
  precision, shared nodes) of one prism of ``--facets`` faces per pin, tangent to the pin.
  LIGGGHTS 3.8 does not represent them faithfully (measured, see the README): with its
  faces distinct a ball touches a face and the next face's edge at once beyond an overlap
  of r² tan²(π/N)/2R, which stiffens the contact (e 0.864-0.872 instead of 0.900 at
  0.3-1 m/s); with a pin's faces made one surface (``curvature`` above their angle,
  ``curvature_tolerant yes``, what this mode writes) contacts near a face's edge are
  dropped and a few balls pass through a pin; and it visits every triangle at every step,
  1.2 ms per step for the board's 320 000 triangles.
- plates and side walls are primitive granular walls; each surface has its own material
  (atom types 2-5), the ball is type 1, and ball-ball contacts are excluded.

The laws are matched as closely as LIGGGHTS allows:

- ``--law latching-spring``: LIGGGHTS has no Walton-Braun latching spring. Its
  ``hooke/hysteresis`` (Luding's) unloads along k2 = k1 + (k2max - k1) δ_max / δ_lim, a
  stiffness growing with the largest overlap, so e depends on the impact speed; it is not
  the latching spring. The closest is the linear spring-dashpot ``hooke/stiffness`` with
  k_n = galton's K1 and the dashpot set for each surface's e (e = exp(-γ t_c / 2)): the same
  e at every speed and about the same contact time, but another force history (and the
  dashpot pulls slightly at the end of a contact). Tangential: ``tangential history`` with
  the tangential dashpot off, each surface's μ, and k_t from β₀ as galton sets it, over the
  dashpot's contact time: the same spring-slider with the same sticking-regime β₀.
- ``--law hertz-mindlin``: LIGGGHTS' ``hertz`` with ``tangential history`` is the same
  elastic law as galton's (K = 4/3 E* sqrt(R*), Mindlin's k_t = 8 G* sqrt(R* δ)), with
  ``limitForce on`` (never attractive, as galton). With spherical pins both take
  R* = R r/(R + r); a mesh wall has R* = R where galton's crossed cylinder has
  R* = sqrt(R R_x), so with ``--pins cylinders`` the pins' LIGGGHTS material (E, ν) is
  chosen so that its K and C equal galton's. The damping differs by design: LIGGGHTS'
  (Tsuji's, ∝ δ^{1/4}) keeps e the same at every speed, galton's viscoelastic one (∝ δ^{1/2})
  gives e(v) with e at the reference speed; ``--elastic`` sets e = 1 everywhere, where the
  two laws are identical.

``--check`` runs only the single-impact comparisons.
"""

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import galton
from galton.config import parse_overrides
from galton.analysis.dispersion import variance_diffusion
from galton.analysis.velocities import mean_with_interval
from galton.dem.params import SURFACES
from galton.dem.runner import initial_states, run_dem, simulate

PIN_DENSITY_FACTOR = 1e6

#: LIGGGHTS atom types: the ball, and one material per surface.
TYPES = {"ball": 1, "pins": 2, "back_plate": 3, "cover_plate": 4, "walls": 5}
#: Impact speeds (m/s) and tangential-to-normal ratios ψ of the single-impact comparison.
SPEEDS = (0.02, 0.05, 0.1, 0.3, 1.0)
PSIS = (0.02, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0, 3.0)


def ensure_liggghts():
    """Path of the ``liggghts`` binary, installing Debian's package if needed."""
    found = shutil.which("liggghts")
    if found:
        return found
    print("installing LIGGGHTS (Debian package liggghts) ...", file=sys.stderr)
    subprocess.run(["apt-get", "update", "-qq"], check=True)
    subprocess.run(["apt-get", "install", "-y", "-qq", "liggghts"], check=True)
    return shutil.which("liggghts")


def _dashpot(restitution, stiffness, mass):
    """γ (1/s) of LIGGGHTS' mass-scaled dashpot F = k δ - γ m v that gives restitution e."""
    log_e = np.log(restitution)
    return 2.0 * np.sqrt(stiffness / mass) * -log_e / np.sqrt(np.pi**2 + log_e**2)


def _pair_table(per_surface, fill=0.0):
    """A 5 × 5 LIGGGHTS peratomtypepair table: ball-surface entries from ``per_surface``
    (name -> value), ``fill`` elsewhere (those pairs never touch)."""
    table = np.full((5, 5), float(fill))
    for name in SURFACES:
        j = TYPES[name] - 1
        table[0, j] = table[j, 0] = per_surface[name]
    return "5 " + " ".join(f"{v:.10g}" for v in table.ravel())


def pin_material(board, params):
    """(E, ν) of mesh-wall pins for LIGGGHTS' hertz, matched to galton's cylinder K and C."""
    k_hertz, mindlin, _ = params.hertz[SURFACES.index("pins")]
    root = np.sqrt(0.5 * board.particle_diameter)
    modulus, shear = k_hertz / (4 / 3 * root), mindlin / (8 * root)  # the E* and G* LIGGGHTS must see
    e_ball, nu_ball = params.youngs_modulus, params.poisson_ratio
    a = 1 / modulus - (1 - nu_ball**2) / e_ball  # (1 - ν²)/E of the pin
    b = 1 / shear - 2 * (2 - nu_ball) * (1 + nu_ball) / e_ball  # 2 (2 - ν)(1 + ν)/E of the pin
    q = b / (2 * a)  # (2 - ν)/(1 - ν)
    nu = (q - 2) / (q - 1)
    return (1 - nu**2) / a, nu


def write_pin_mesh(board, path, facets, near=None, reach=None):
    """ASCII VTK mesh (full double precision, shared nodes) of the pins as prisms of
    ``facets`` faces tangent to each pin, from z = 0 to the plate gap; only pins within
    ``reach`` of a point of ``near`` (n, 2) when given. Returns the number of pins written."""
    pins = board.pin_positions()[:, 1:]
    if near is not None:
        distance = np.min(np.hypot(pins[:, None, 0] - near[None, :, 0], pins[:, None, 1] - near[None, :, 1]), axis=1)
        pins = pins[distance < reach]
    angles = 2 * np.pi * (np.arange(facets) + 0.5) / facets
    vertex_radius = 0.5 * board.pin_diameter / np.cos(np.pi / facets)
    ring = vertex_radius * np.column_stack([np.cos(angles), np.sin(angles)])  # (facets, 2)
    # nodes of pin i: ring at z = 0 (i * 2 facets + j), ring at the cover plate (+ facets)
    nodes = np.empty((len(pins), 2, facets, 3))
    nodes[:, :, :, :2] = pins[:, None, None, :] + ring[None, None, :, :]
    nodes[:, 0, :, 2], nodes[:, 1, :, 2] = 0.0, board.plate_gap
    j = np.arange(facets)
    base = 2 * facets * np.arange(len(pins))[:, None]
    low, low_next, high, high_next = base + j, base + (j + 1) % facets, base + facets + j, base + facets + (j + 1) % facets
    cells = np.concatenate([np.stack([low, low_next, high_next], -1).reshape(-1, 3),
                            np.stack([low, high_next, high], -1).reshape(-1, 3)])
    with open(path, "w") as stream:
        stream.write(f"# vtk DataFile Version 2.0\ngalton pins\n(LIGGGHTS reads the dataset line quoted and skips the first line as a comment)\nASCII\n\"DATASET UNSTRUCTURED_GRID\"\n"
                     f"POINTS {nodes.size // 3} double\n")
        np.savetxt(stream, nodes.reshape(-1, 3), fmt="%.17g")
        stream.write(f"CELLS {len(cells)} {4 * len(cells)}\n")
        np.savetxt(stream, np.column_stack([np.full(len(cells), 3), cells]), fmt="%d")
        stream.write(f"CELL_TYPES {len(cells)}\n")
        np.savetxt(stream, np.full(len(cells), 5), fmt="%d")
    return len(pins)


def write_case(config, initial, folder, time_limit, gravity=True, dump_every=None, facets=32, near_pins=False,
               skin=None, curvature_factor=1.1):
    """Write ``in.galton``, ``data.galton`` and ``pins.vtk`` for balls starting at ``initial``
    (n, 9); ``near_pins`` meshes only the pins near the starting positions (single impacts);
    ``skin`` is LIGGGHTS' neighbour skin (m; default 0.1 d_b: a mesh contact costs per
    candidate triangle, so a small skin, rebuilt more often, is the faster).

    Returns the dump file name.
    """
    board, params = config.board, config.dem
    folder = Path(folder)
    skin = 0.1 * board.particle_diameter if skin is None else skin
    density = params.mass / (np.pi / 6 * board.particle_diameter**3)
    exit_y = -board.height - board.contact_distance
    lines = [f"{i + 1} 1 {board.particle_diameter:.12g} {density:.12g} {s[0]:.15g} {s[1]:.15g} {s[2]:.15g}"
             for i, s in enumerate(initial)]
    velocities = [f"{i + 1} {s[3]:.15g} {s[4]:.15g} {s[5]:.15g} {s[6]:.15g} {s[7]:.15g} {s[8]:.15g}"
                  for i, s in enumerate(initial)]
    spheres = board.pin_shape == "sphere"
    if spheres:  # frozen atoms, never integrated, 10⁶ times as dense: the reduced mass is the ball's
        for k, (_, x, y) in enumerate(board.pin_positions()):
            lines.append(f"{len(initial) + k + 1} 2 {board.pin_diameter:.12g} {density * PIN_DENSITY_FACTOR:.12g} "
                         f"{x:.15g} {y:.15g} {board.pin_z:.15g}")
            velocities.append(f"{len(initial) + k + 1} 0 0 0 0 0 0")
    else:
        write_pin_mesh(board, folder / "pins.vtk", facets, near=initial[:, :2] if near_pins else None,
                       reach=3 * board.contact_distance)
    top = float(initial[:, 1].max()) + 0.01
    (folder / "data.galton").write_text(
        "galton board for LIGGGHTS\n\n"
        f"{len(lines)} atoms\n5 atom types\n\n"
        f"{-0.01:.6g} {board.width + 0.01:.12g} xlo xhi\n{exit_y - 0.05:.12g} {top:.12g} ylo yhi\n"
        f"{-0.001:.6g} {board.plate_gap + 0.001:.12g} zlo zhi\n\n"
        "Atoms\n\n" + "\n".join(lines) + "\n\nVelocities\n\n" + "\n".join(velocities) + "\n")
    surfaces = params.surfaces
    friction = {name: m.friction for name, m in surfaces.items()}
    hertz = surfaces["pins"].contact_law == "hertz-mindlin"
    if hertz:
        pin_modulus, pin_poisson = (pin_material(board, params) if not spheres
                                    else (surfaces["pins"].youngs_modulus, surfaces["pins"].poisson_ratio))
        moduli = [params.youngs_modulus, pin_modulus] + [surfaces[n].youngs_modulus for n in SURFACES[1:]]
        ratios = [params.poisson_ratio, pin_poisson] + [surfaces[n].poisson_ratio for n in SURFACES[1:]]
        materials = f"""fix m1 all property/global youngsModulus peratomtype {" ".join(f"{v:.10g}" for v in moduli)}
fix m2 all property/global poissonsRatio peratomtype {" ".join(f"{v:.10g}" for v in ratios)}
fix m3 all property/global coefficientRestitution peratomtypepair {_pair_table({n: m.restitution for n, m in surfaces.items()}, 1.0)}
fix m4 all property/global coefficientFriction peratomtypepair {_pair_table(friction)}"""
        model = "model hertz tangential history"
        keywords = "tangential_damping off limitForce on"
    else:
        kn = {name: params.stiffness for name in SURFACES}
        gamman = {name: _dashpot(m.restitution, params.stiffness, params.mass) for name, m in surfaces.items()}
        # The same β₀ as galton: k_t = (2m/7) (arccos(-β₀) / t_contact)², with the dashpot's
        # own contact time π / ω_d (galton's latching spring holds a contact (1 + e)/2 as long).
        contact_time = {name: np.pi / np.sqrt(params.stiffness / params.mass - gamman[name] ** 2 / 4)
                        for name in SURFACES}
        kt = {name: 2 * params.mass / 7 * (np.arccos(-m.tangential_restitution) / contact_time[name]) ** 2
              for name, m in surfaces.items()}
        materials = f"""fix m1 all property/global kn peratomtypepair {_pair_table(kn)}
fix m2 all property/global kt peratomtypepair {_pair_table(kt)}
fix m3 all property/global gamman peratomtypepair {_pair_table(gamman)}
fix m4 all property/global gammat peratomtypepair {_pair_table({n: 0.0 for n in SURFACES})}
fix m5 all property/global coefficientFriction peratomtypepair {_pair_table(friction)}"""
        model = "model hooke/stiffness tangential history"
        keywords = "tangential_damping off"
    # Mesh faces of one pin that meet at under the "curvature" angle count as one surface, so
    # that a ball touches a pin once, not once per face (see the module docstring).
    pin_mesh = (f"fix pinmesh all mesh/surface file pins.vtk type 2 curvature {curvature_factor * 360 / facets:.6g}"
                f"{' curvature_tolerant yes' if curvature_factor > 1 else ''}\n"
                f"fix pins balls wall/gran {model} mesh n_meshes 1 meshes pinmesh {keywords}")
    g = board.gravity()
    gravity_magnitude = float(np.linalg.norm(g))
    dump_every = dump_every or params.steps_per_sample
    chunk = int(round(0.5 / params.time_step))
    chunks = int(np.ceil(time_limit / 0.5))
    script = f"""# written by galton's benchmarks/peer/liggghts.py from config {config.name}
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
read_data data.galton
neighbor {skin:.6g} bin
neigh_modify delay 0 every 1 check yes exclude type 1 1{" exclude type 2 2" if spheres else ""}
hard_particles yes
{materials}
pair_style gran {model} {keywords}
pair_coeff * *
timestep {params.time_step:.15g}
group balls type 1
{"" if spheres else pin_mesh}
fix integrate balls nve/sphere
{"" if not gravity else f"fix gravity balls gravity {gravity_magnitude:.12g} vector {g[0]:.12g} {g[1]:.12g} {g[2]:.12g}"}
fix back balls wall/gran {model} primitive type 3 zplane 0.0 {keywords}
fix cover balls wall/gran {model} primitive type 4 zplane {board.plate_gap:.15g} {keywords}
fix left balls wall/gran {model} primitive type 5 xplane 0.0 {keywords}
fix right balls wall/gran {model} primitive type 5 xplane {board.width:.15g} {keywords}
thermo_style custom step atoms
thermo {chunk}
thermo_modify lost ignore norm no
dump balls balls custom {dump_every} dump.balls id x y z vx vy vz omegax omegay omegaz
dump_modify balls sort id
variable left equal count(balls)
variable chunk loop {chunks}
label loop
run {min(chunk, int(np.ceil(time_limit / params.time_step)))}
if "${{left}} < 1" then "jump SELF done"
next chunk
jump SELF loop
label done
"""
    (folder / "in.galton").write_text(script)
    return "dump.balls"


def read_dump(path):
    """Snapshots of a LIGGGHTS custom dump: list of (step, array (n, 10): id, x, y, z, v, ω)."""
    snapshots = []
    with open(path) as stream:
        lines = iter(stream)
        for line in lines:
            if line.startswith("ITEM: TIMESTEP"):
                step = int(next(lines))
            elif line.startswith("ITEM: NUMBER OF ATOMS"):
                count = int(next(lines))
            elif line.startswith("ITEM: ATOMS"):
                rows = [next(lines).split() for _ in range(count)]
                snapshots.append((step, np.array(rows, dtype=float).reshape(count, 10)))
    return snapshots


def run_case(binary, folder):
    """Run LIGGGHTS in ``folder``; returns its wall time (s)."""
    start = time.perf_counter()
    done = subprocess.run([binary, "-in", "in.galton", "-echo", "none", "-screen", "screen.liggghts", "-log", "log.liggghts"],
                          cwd=folder, capture_output=True, text=True)
    if done.returncode != 0:
        log = (Path(folder) / "log.liggghts").read_text()[-3000:] if (Path(folder) / "log.liggghts").exists() else ""
        raise RuntimeError(f"LIGGGHTS failed ({done.returncode}):\n{done.stderr[-2000:]}\n{log}")
    return time.perf_counter() - start


def liggghts_ensemble(binary, config, initial, folder, facets):
    """Exit displacement (m) and residence time (s) of each ball that left the board."""
    write_case(config, initial, folder, config.dem.time_limit, facets=facets)
    wall = run_case(binary, folder)
    exit_y = -config.board.height - config.board.contact_distance
    residence = np.full(len(initial), np.nan)
    exit_x = np.full(len(initial), np.nan)
    dt = config.dem.time_step
    previous = {}
    for step, atoms in read_dump(Path(folder) / "dump.balls"):
        for row in atoms:
            ball = int(row[0]) - 1
            if np.isnan(residence[ball]) and row[2] < exit_y:
                # interpolate the crossing of exit_y between this snapshot and the one before
                step0, x0, y0 = previous.get(ball, (step, row[1], row[2]))
                share = (y0 - exit_y) / (y0 - row[2]) if y0 != row[2] else 1.0
                residence[ball] = (step0 + share * (step - step0)) * dt
                exit_x[ball] = x0 + share * (row[1] - x0)
            previous[ball] = (step, row[1], row[2])
    exited = np.isfinite(residence)
    return exit_x[exited] - initial[exited, 0], residence[exited], wall


def statistics(displacement, residence, height):
    """Residence time, V_y, exit σ and D = σ²/2t̄, each (value, half-width of its 95 % interval)."""
    n = len(displacement)
    t = mean_with_interval(residence)
    vy = mean_with_interval(height / residence)
    sigma = float(np.std(displacement, ddof=1))
    d, d_err = variance_diffusion(displacement, t.mean)
    return {"residence time (s)": (t.mean, t.high - t.mean), "V_y (cm/s)": (100 * vy.mean, 100 * (vy.high - vy.mean)),
            "exit σ (cm)": (100 * sigma, 100 * 1.96 * sigma / np.sqrt(2 * (n - 1))),
            "D (cm²/s)": (1e4 * d, 1e4 * 1.96 * d_err)}


def impact_states(board, target, normal_speeds, psis, gap=1e-6):
    """One ball per (speed, ψ) pair, each aimed at its own pin of row 0 (``"pin"``, slipping
    along the pin's axis z) or its own lattice hole onto the back plate (``"plate"``,
    slipping along x), far enough apart never to meet. Returns (states (n, 9), the unit
    normal into the ball, the tangent axis)."""
    radius = 0.5 * board.particle_diameter
    states = []
    for i, (speed, psi) in enumerate(zip(normal_speeds, psis)):
        state = np.zeros(9)
        k = i - len(psis) // 2
        x = board.centre_x + k * board.pin_pitch
        if target == "pin":  # in the plane of a spherical pin's centre: head-on
            state[:3] = x - board.contact_distance - gap, 0.0, board.pin_z if board.pin_shape == "sphere" \
                else 0.5 * board.plate_gap
            state[3], state[5] = speed, psi * speed
        else:
            state[:3] = x + 0.5 * board.pin_pitch, -board.row_spacing / 3, radius + gap
            state[5], state[3] = -speed, psi * speed
        states.append(state)
    normal = np.array([-1.0, 0, 0]) if target == "pin" else np.array([0, 0, 1.0])
    return np.array(states), normal, (2 if target == "pin" else 0)


def impact_results(final, initial, normal, tangent, radius):
    """e and β of each ball's impact from its final state (n, 9)."""
    v, w = final[:, 3:6], final[:, 6:9]
    contact_velocity = v + np.cross(w, -radius * normal)
    speed = -(initial[:, 3:6] @ normal)
    slip = initial[:, 3 + tangent]
    e = (v @ normal) / speed
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.where(slip != 0, -contact_velocity[:, tangent] / slip, np.nan)
    return e, beta


def single_impacts(binary, config, folder, facets):
    """e(v) at ψ = 0 and β(ψ) at v_n = 0.1 m/s on a pin and on the back plate, in both codes:
    ``{(target, kind): (x values, galton, LIGGGHTS)}``."""
    board, params = config.board, config.dem
    radius = 0.5 * board.particle_diameter
    results = {}
    for target in ("pin", "plate"):
        speeds = np.concatenate([SPEEDS, np.full(len(PSIS), 0.1)])
        psis = np.concatenate([np.zeros(len(SPEEDS)), PSIS])
        initial, normal, tangent = impact_states(board, target, speeds, psis)
        limit = 1e-6 / speeds.min() + 3 * params.collision_time
        own = simulate(board, params, initial, gravity=np.zeros(3), time_limit=limit, histories=False)
        case = Path(folder) / f"impacts-{target}"
        case.mkdir(parents=True, exist_ok=True)
        write_case(config, initial, case, limit, gravity=False, dump_every=int(np.ceil(limit / params.time_step)),
                   facets=facets, near_pins=True)
        run_case(binary, case)
        peer_final = read_dump(case / "dump.balls")[-1][1][:, 1:]
        e_own, beta_own = impact_results(own["final_state"], initial, normal, tangent, radius)
        e_peer, beta_peer = impact_results(peer_final, initial, normal, tangent, radius)
        n = len(SPEEDS)
        results[(target, "e(v)")] = (speeds[:n], e_own[:n], e_peer[:n])
        results[(target, "β(ψ)")] = (psis[n:], beta_own[n:], beta_peer[n:])
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", action="append", help="galton preset or config (repeat; default njit-90, njit-70)")
    parser.add_argument("--drops", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--law", choices=("latching-spring", "hertz-mindlin"), default="latching-spring",
                        help="the contact law of every surface in galton; LIGGGHTS runs its nearest")
    parser.add_argument("--elastic", action="store_true", help="e = 1 on every surface")
    parser.add_argument("--pins", choices=("spheres", "cylinders"), default="spheres",
                        help="spheres in both codes (exact), or cylinders (a mesh in LIGGGHTS: see above)")
    parser.add_argument("--facets", type=int, default=32, help="faces of each pin's prism in LIGGGHTS")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a config override for both codes, e.g. board.rows=30 (repeat)")
    parser.add_argument("--check", action="store_true", help="only the single-impact comparisons")
    parser.add_argument("--keep", help="keep the LIGGGHTS cases in this folder")
    args = parser.parse_args()
    binary = ensure_liggghts()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="galton-liggghts-"))
    work.mkdir(parents=True, exist_ok=True)
    overrides = {f"{name}.contact_law": args.law for name in SURFACES}
    if args.pins == "spheres":
        overrides["board.pin_shape"] = "sphere"
    if args.elastic:
        overrides.update({f"{name}.restitution": 1.0 for name in SURFACES})
    overrides.update(parse_overrides(args.set))
    for preset in args.preset or ["njit-90", "njit-70"]:
        config = galton.load_config(preset, overrides)
        if args.pins == "spheres":  # in the plane the ball rides in: on the back plate if tilted
            radius = 0.5 * config.board.particle_diameter
            tilted = config.board.gravity()[2] != 0.0
            config = galton.load_config(preset, {**overrides, "board.pin_z": f"{radius if tilted else 0.5 * config.board.plate_gap} m"})
        folder = work / config.name
        folder.mkdir(exist_ok=True)
        print(f"\n{config.name}, {args.law}{' (elastic)' if args.elastic else ''}: single impacts, galton | LIGGGHTS")
        for (target, kind), (x, own, peer) in single_impacts(binary, config, folder, args.facets).items():
            label = "v (m/s)" if kind == "e(v)" else "ψ"
            print(f"| {target} {kind}: {label} | " + " | ".join(f"{v:g}" for v in x) + " |")
            print("|---|" + "---|" * len(x))
            print("| galton | " + " | ".join(f"{v:.3f}" for v in own) + " |")
            print("| LIGGGHTS | " + " | ".join(f"{v:.3f}" for v in peer) + " |")
        if args.check:
            continue
        initial = initial_states(config.board, config.release, args.seed, 0, args.drops)
        displacement, residence, peer_wall = liggghts_ensemble(binary, config, initial, folder, args.facets)
        run_dem(config, drops=2, seed=args.seed, histories=False)  # compile and load the cache first
        start = time.perf_counter()
        ds = run_dem(config, drops=args.drops, seed=args.seed, histories=False)
        own_wall = time.perf_counter() - start
        exited = ds.exited.values
        own = statistics((ds.exit_x - ds.release_x).values[exited], ds.residence_time.values[exited],
                         config.board.height)
        peer = statistics(displacement, residence, config.board.height)
        print(f"{config.name}: {args.drops} drops (galton {int(exited.sum())} exited, LIGGGHTS {len(residence)})")
        print("| quantity | galton | LIGGGHTS | difference / combined 95 % |")
        print("|---|---|---|---|")
        for name in own:
            (a, da), (b, db) = own[name], peer[name]
            print(f"| {name} | {a:.3g} ± {da:.2g} | {b:.3g} ± {db:.2g} | {(a - b) / np.hypot(da, db):+.2f} |")
        simulated = {"galton": ds.residence_time.values.sum(), "LIGGGHTS": residence.sum()}
        print(f"| wall time per simulated ball-second, {args.drops} balls (s) | "
              f"{own_wall / simulated['galton']:.3g} | {peer_wall / simulated['LIGGGHTS']:.3g} | — |")
    print(f"\ncases in {work}")


if __name__ == "__main__":
    main()

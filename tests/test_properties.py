"""Property tests: any config either builds finite parameters or is refused with ConfigError."""

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from galton import load_config
from galton.config import SCHEMA, preset_settings
from galton.errors import ConfigError

UNITS = ["m", "mm", "cm", "in", "s", "ms", "kg/m^3", "N/m", "m/s", "s/m", "deg", "%", "", "parsec", "kg"]
NUMBERS = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0, 1, -1, 1e-30, 1e30, 10**20]))
VALUES = st.one_of(NUMBERS, st.booleans(), st.text(max_size=12),
                   st.builds(lambda n, u: f"{n} {u}", NUMBERS, st.sampled_from(UNITS)))
KEYS = st.sampled_from([f"{section}.{key}" for section, keys in SCHEMA.items() for key in keys
                        if key not in ("drops", "rows")])


def _near_preset(key, factor):
    """The preset's own value of ``key`` scaled by ``factor`` (units kept): a plausible edit."""
    value = PRESET.get(key)
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int):
        return max(1, int(value * factor))
    if isinstance(value, float):
        return value * factor
    number, _, unit = str(value).partition(" ")
    top, _, bottom = number.partition("/")
    try:
        return f"{float(top) / float(bottom or 1) * factor!r} {unit}".strip()
    except ValueError:  # a word such as "triangular": kept
        return value


PRESET = {f"{section}.{key}": v for section, keys in preset_settings("njit-90").items() for key, v in keys.items()}
#: Either wild values, or plausible edits of the preset's (so that a fair share of draws builds).
OVERRIDES = st.one_of(st.dictionaries(KEYS, VALUES, min_size=1, max_size=3),
                      st.lists(st.builds(lambda k, f: (k, _near_preset(k, f)), KEYS, st.floats(0.5, 2.0)),
                               min_size=1, max_size=3).map(dict))


def test_any_config_builds_or_is_refused_with_its_key():
    built = []

    @settings(max_examples=300, deadline=None)
    @given(OVERRIDES)
    @example({"cover_plate.restitution": 3.650809563563956e-306})  # e² underflowed: K1 / e² divided by zero
    @example({"dem.max_overlap": 3.650809563563956e-306})  # the stiffness overflowed
    def check(overrides):
        try:
            config = load_config("njit-90", overrides)
        except ConfigError as error:
            assert error.key  # a key, a value and a reason; never another exception
            built.append(False)
            return
        built.append(True)
        dem, board = config.dem, config.board
        for value in (dem.mass, dem.stiffness, dem.time_step, dem.sample_interval, dem.time_limit, board.width,
                      board.plate_gap, board.pin_pitch, board.angle, config.release.offset, config.map.c):
            assert math.isfinite(value)
        assert all(math.isfinite(v) for v in dem.surface_table().ravel())

    check()
    # a test that passes when every draw is refused tests only the refusals
    assert sum(built) >= 0.25 * len(built), f"{sum(built)} of {len(built)} drawn configs built"


# --- the command line: any flags either run to finite outputs or are refused on one line ---

# A few drops unless --drops says otherwise: the preset's 1500 with a drawn --batch-size 1
# would be 1500 separate store writes (minutes), which tests nothing more.
BOARD = '[board]\nrows = 3\nwidth = "6 cm"\n[dem]\ndrops = 6\ntime_limit = "1 s"\n[map]\ndrops = 300\n'
QUANTITIES = st.one_of(st.builds(lambda n, u: f"{n}{u}", NUMBERS, st.sampled_from(UNITS)), st.text(max_size=8))
WHOLE = st.one_of(st.integers(-5, 3000), st.sampled_from([2**63, 2**64, 10**12]), st.text(max_size=4))
WINDOWS = st.one_of(st.builds(lambda a, b: f"{a}:{b}", QUANTITIES, QUANTITIES),
                    st.builds(lambda a, b: f"{a}:{b}", st.integers(-2, 6), st.integers(-2, 6)), st.text(max_size=6))
COMMON = {"--fit-window": WINDOWS, "--bin-width": QUANTITIES, "--convention": st.sampled_from(["standard", "x"])}
MAP_FLAGS = {**COMMON, "--c": QUANTITIES, "--drops": WHOLE, "--seed": WHOLE, "--residence-time": QUANTITIES,
             "--trajectories": st.sampled_from(["auto", "yes", "no", "maybe"]),
             "--sweep": st.builds(lambda a, b, c: f"{a}:{b}:{c}", QUANTITIES, QUANTITIES, QUANTITIES)}
RUN_FLAGS = {**COMMON, "--drops": st.one_of(st.integers(-1, 3), st.sampled_from([10**12]), st.text(max_size=3)),
             "--seed": WHOLE, "--batch-size": st.one_of(st.integers(-1, 3), st.text(max_size=3)),
             "--vacf-cutoff": QUANTITIES}


#: Flags a user would plausibly give (so that a fair share of the drawn command lines runs).
_SENSIBLE = {
    "--fit-window": st.sampled_from(["10:40", "0.05s:0.2s", "0.1s:0.5s"]),
    "--bin-width": st.builds(lambda w: f"{w:.3f}cm", st.floats(0.2, 1.0)),
    "--convention": st.sampled_from(["standard", "reference"]),
    "--seed": st.integers(0, 100),
}
MAP_SENSIBLE = {**_SENSIBLE, "--c": st.builds(lambda c: f"{c:.3f}in", st.floats(0.1, 0.5)),
                "--drops": st.integers(10, 400), "--residence-time": st.builds(lambda t: f"{t:.2f}s", st.floats(1, 10)),
                "--trajectories": st.sampled_from(["auto", "yes", "no"]),
                "--sweep": st.sampled_from(["0.2in:0.3in:0.05in", "0.1in:0.4in:0.1in"])}
RUN_SENSIBLE = {**_SENSIBLE, "--drops": st.integers(2, 8), "--batch-size": st.integers(1, 4),
                "--vacf-cutoff": st.builds(lambda t: f"{t:.3f}s", st.floats(0.01, 0.3))}


def _flags(table):
    return st.dictionaries(st.sampled_from(sorted(table)), st.none(), max_size=4).flatmap(
        lambda chosen: st.fixed_dictionaries({flag: table[flag] for flag in chosen}))


def _command_outcome(command, flags):
    """Run `galton COMMAND small.toml FLAGS --out DIR` in this process: (status, stderr, DIR)."""
    import contextlib
    import io
    import tempfile
    from pathlib import Path

    from galton.cli import main

    folder = Path(tempfile.mkdtemp(prefix="galton-property-"))
    (folder / "small.toml").write_text(BOARD)
    argv = [command, str(folder / "small.toml"), "--out", str(folder / "out")]
    if command == "run":
        argv.append("--no-progress")
    for flag, value in flags.items():
        argv.append(f"{flag}={value}")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(argv)
        except SystemExit as stop:  # argparse refusals
            status = stop.code
    return status, err.getvalue(), folder / "out"


def _check_outcome(status, err, out):
    import json

    assert "Traceback" not in err
    assert status in (0, 2), err
    if status == 2:
        errors = [line for line in err.strip().splitlines() if "error:" in line]
        assert len(errors) == 1 and err.strip().splitlines()[-1] == errors[0], err
        return
    summary = json.loads((out / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in summary"))

    def finite(value):
        if isinstance(value, dict):
            return all(finite(v) for v in value.values())
        if isinstance(value, list):
            return all(finite(v) for v in value)
        return not isinstance(value, float) or math.isfinite(value)

    assert finite(summary)


def _drawn_command_lines_run_or_are_refused(command, strategy, max_examples, examples=()):
    """Every drawn command line runs to finite outputs or is refused on one line, and a
    quarter of them run (a test that passes when everything is refused tests only refusals)."""
    ran = []

    def check(flags):
        outcome = _command_outcome(command, flags)
        _check_outcome(*outcome)
        ran.append(outcome[0] == 0)

    for flags in examples:
        check = example(flags)(check)
    # The same draws on every machine: the share that runs is then a property of the
    # strategies, not of the luck of one CI run (random draws once gave 9 of 40 there).
    settings(max_examples=max_examples, deadline=None, derandomize=True, database=None)(given(strategy)(check))()
    assert sum(ran) >= 0.25 * len(ran), f"{sum(ran)} of {len(ran)} drawn command lines ran"


def test_any_map_flags_run_to_finite_outputs_or_are_refused_on_one_line():
    _drawn_command_lines_run_or_are_refused("map", st.one_of(_flags(MAP_FLAGS), _flags(MAP_SENSIBLE)), 40)


def test_any_run_flags_run_to_finite_outputs_or_are_refused_on_one_line():
    # one drop per stored batch, once drawn with the preset's 1500 drops
    _drawn_command_lines_run_or_are_refused("run", st.one_of(_flags(RUN_FLAGS), _flags(RUN_SENSIBLE)), 8,
                                            examples=[{"--batch-size": 1}])

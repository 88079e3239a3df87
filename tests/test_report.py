"""The comparison table and the HTML report: right numbers, every figure, and a real browser."""

import base64
import io
import json
import re
import shutil
import subprocess

import pytest

from galton.cli import main
from galton.compare import Column, Estimate, as_csv, as_markdown, comparison, summary_estimates


def test_comparison_percentages_and_intervals_are_right_to_the_last_digit():
    columns = [Column("dem", "dem", {"vy": Estimate(0.05, 0.04, 0.06), "exit_std": Estimate(0.03)}),
               Column("map", "map", {"exit_std": Estimate(0.036, 0.035, 0.037), "D_msd_row": Estimate(1e-5)}),
               Column("lab", "measured", {"vy": Estimate(0.04), "exit_std": Estimate(0.024, 0.02, 0.028)})]
    table = comparison(columns)
    assert table["reference"] == "lab"  # the measurement, by default
    rows = {row["quantity"]: row["cells"] for row in table["rows"]}
    assert list(rows) == ["vy", "exit_std", "D_msd_row"]
    assert rows["vy"]["dem"]["difference_percent"] == 100 * (0.05 - 0.04) / 0.04
    assert rows["exit_std"]["map"]["difference_percent"] == 100 * (0.036 - 0.024) / 0.024
    assert rows["exit_std"]["lab"]["difference_percent"] == 0.0
    assert rows["vy"]["map"]["value"] is None and rows["D_msd_row"]["dem"]["difference_percent"] is None
    assert "| exit σ (cm) | 3 (+25.0 %) | 3.6 [3.5, 3.7] (+50.0 %) | 2.4 [2, 2.8] |" in as_markdown(table)
    assert as_csv(table).splitlines()[1].startswith("vy,m/s,0.05,0.04,0.06,25.0")
    again = comparison(columns, reference="dem")
    assert {r["quantity"]: r["cells"] for r in again["rows"]}["exit_std"]["lab"]["difference_percent"] == 100 * (0.024 - 0.03) / 0.03
    with pytest.raises(Exception, match="--reference"):
        comparison(columns, reference="nobody")


def test_summary_intervals_follow_their_sources():
    summary = {"exited": 51, "exit_std_m": 0.02, "vy_mean_m_s": 0.05, "vy_mean_m_s_ci95": [0.049, 0.051],
               "radial_slope_m2": 4e-3, "radial_slope_stderr_m2": 4e-4, "D_radial_m2_s": 1e-4,
               "D_msd_m2_s": 2e-4, "D_msd_stderr_m2_s": 1e-5}
    found = summary_estimates(summary, "dem")
    z = 1.959963984540054
    assert found["vy"] == Estimate(0.05, 0.049, 0.051)
    assert found["exit_std"].low == pytest.approx(0.02 * (1 - z / 10))  # σ (1 - z / sqrt(2 (n - 1)))
    assert found["D_radial"].high == pytest.approx(1e-4 * (1 + z * 0.1))  # the slope's relative error
    assert found["D_msd"].low == pytest.approx(2e-4 - z * 1e-5)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A small DEM run, a map run, a sweep and a comparison, made by the real commands."""
    root = tmp_path_factory.mktemp("report")
    config = root / "small.toml"
    config.write_text('[board]\nrows = 8\nwidth = "8 cm"\n[map]\ndrops = 400\n')
    made = {name: root / name for name in ("dem", "map", "sweep", "compare")}
    assert main(["run", str(config), "--drops", "10", "--out", str(made["dem"]), "--no-progress"]) == 0
    assert main(["map", str(config), "--c", "0.3in", "--residence-time", "0.8s", "--out", str(made["map"])]) == 0
    assert main(["map", str(config), "--sweep", "0.1in:0.3in:0.1in", "--drops", "100", "--out", str(made["sweep"])]) == 0
    assert main(["compare", str(made["dem"]), str(made["map"]), "--experiment", "docs/measured-example.toml",
                 "--out", str(made["compare"])]) == 0
    return root, made


def test_compare_writes_its_table(folders):
    _, made = folders
    table = json.loads((made["compare"] / "comparison.json").read_text())
    assert [c["kind"] for c in table["columns"]] == ["dem", "map", "measured"]
    assert (made["compare"] / "comparison.md").read_text().count("\n") == len(table["rows"]) + 2
    assert (made["compare"] / "comparison.csv").exists()


def test_report_holds_every_figure_and_table_and_renders_in_a_browser(folders, tmp_path):
    from PIL import Image

    root, made = folders
    report = tmp_path / "report.html"
    assert main(["report", *map(str, made.values()), "--out", str(report)]) == 0
    text = report.read_text()
    images = re.findall(r"<img src='data:image/png;base64,([^']+)' alt='([^']*)'", text)
    pngs = [p for folder in made.values() for p in folder.glob("*.png")]
    assert len(images) == len(pngs) > 5
    for data, caption in images:
        Image.open(io.BytesIO(base64.b64decode(data))).verify()  # a whole PNG
        assert len(caption) > 20  # says what the figure shows
    assert text.count("<table>") == 5  # two runs, the comparison folder, the sweep's facts, the runs' comparison
    assert "<script" not in text and "http" not in text.replace("http://www.w3.org", "")
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no Chromium here (Debian: apt-get install chromium); .ci/run installs it")
    probe = tmp_path / "probe.html"  # the report plus a test-only script that counts broken images
    probe.write_text(text.replace("</body>", "<script>window.onload = () => { document.title = 'broken=' + "
                                  "[...document.images].filter(i => !i.complete || i.naturalWidth === 0).length "
                                  "+ ' of ' + document.images.length; };</script></body>"))
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=5000"]
    dom = subprocess.run([browser, *flags, "--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=120)
    assert f"<title>broken=0 of {len(images)}</title>" in dom.stdout, dom.stderr[-2000:]
    shot = tmp_path / "shot.png"
    subprocess.run([browser, *flags, f"--screenshot={shot}", "--window-size=1200,1600", report.as_uri()],
                   capture_output=True, timeout=120, check=True)
    pixels = Image.open(shot).convert("L")
    assert pixels.getextrema()[0] < 100 and sum(1 for n in pixels.histogram() if n) > 20  # text, figures: not blank

"""`wspd-cl bench --truth`: the pipeline end to end at small sizes (files, columns, sections kept;
not timings), and the page's answers computed from exact synthetic records."""
import csv
import json

import pytest

from conftest import SCENES
from wspd_cl.bench.report import DISCUSSION_END, DISCUSSION_START
from wspd_cl.bench.truth_section import COLUMNS, equal_flip, vpl_needs
from wspd_cl.cli import main
from wspd_cl.methods import METHOD_NAMES


def _record(sweep, method, seconds, flip, vpls=None, clamp=0.01, spp=None, scene="s"):
    return {"sweep": sweep, "scene": scene, "method": method, "vpls": vpls, "clamp": clamp,
            "spp": spp, "seconds": seconds, "flip": flip}


def test_equal_flip_of_power_laws():
    """VPL images 1 s / 0.1, 2 s / 0.05, then a plateau; Mitsuba's FLIP = 0.3 (t / 0.5)^-1/2.
    At FLIP 0.05 the VPL side takes 2 s, Mitsuba 18 s: ratio 9; at 0.1, 1 s against 4.5 s."""
    recs = [_record("vpls", "brute", 1.0, 0.1, 1000), _record("method", "wspd", 2.0, 0.05, 10_000),
            _record("vpls", "brute", 4.0, 0.045, 100_000)]
    recs += [_record("mitsuba", "mitsuba", t, 0.3 * (t / 0.5) ** -0.5, spp=k)
             for k, t in enumerate((0.5, 2.0, 8.0, 32.0, 128.0))]
    rows = {round(r["flip"], 6): r for r in equal_flip(recs, "s")}
    assert rows[0.05]["vpl_s"] == pytest.approx(2.0)
    assert rows[0.05]["mitsuba_s"] == pytest.approx(18.0)
    assert rows[0.05]["ratio"] == pytest.approx(9.0)
    assert rows[0.05]["vpl_method"] == "wspd 10,000 VPLs"
    assert rows[0.1]["ratio"] == pytest.approx(4.5)
    assert min(rows) == pytest.approx(0.045)          # the range both reach, down to the plateau


def test_equal_flip_when_the_vpl_bias_is_above_the_path_tracer():
    recs = [_record("vpls", "brute", 1.0, 0.5, 1000),
            _record("mitsuba", "mitsuba", 0.1, 0.2, spp=4), _record("mitsuba", "mitsuba", 0.4, 0.1, spp=16)]
    assert equal_flip(recs, "s") == []


def test_vpl_needs_names_the_fewest_vpls_and_the_best_clamp():
    recs = [_record("vpls", "brute", 1, f, n) for n, f in ((1000, 0.2), (10_000, 0.06),
                                                            (100_000, 0.04), (1_000_000, 0.03))]
    recs += [_record("clamp", "brute", 1, f, 100_000, clamp=c)
             for c, f in ((1e-4, 0.05), (0.01, 0.04), (0.05, 0.07))]
    line = vpl_needs(recs, "s")
    assert line.startswith("FLIP ≤ 0.05 from 100,000 VPLs at clamp 0.01")
    assert "0.01 gives the least FLIP (0.040)" in line
    assert vpl_needs(recs[:2], "s").startswith("FLIP 0.05 not reached up to 10,000 VPLs")


def test_quick_truth_bench_writes_its_section_and_keeps_the_page(tmp_path):
    pytest.importorskip("mitsuba", reason="bench --truth needs Mitsuba 3: pip install '.[truth]'")
    pytest.importorskip("flip_evaluator", reason="bench --truth needs FLIP: pip install '.[metrics]'")
    page, cache = tmp_path / "r.md", tmp_path / "cache"
    page.write_text(f"# R\n\n{DISCUSSION_START}\nwords of a person\n{DISCUSSION_END}\n")
    args = ["bench", "--truth", str(SCENES / "cornell_box.toml"), "--quick", "--vpls", "300",
            "600", "--resolution", "16x12", "--truth-spp", "64", "-o", str(page),
            "--cache", str(cache)]
    assert main(args) == 0
    text = page.read_text()
    assert "## Against the path-traced truth (Mitsuba 3)" in text and "words of a person" in text
    assets = tmp_path / "r"
    with open(assets / "truth.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == COLUMNS
        rows = list(reader)
    sweeps = {(r["sweep"], r["method"], r["vpls"], r["clamp"], r["spp"]) for r in rows}
    assert {("vpls", "brute", n, "0.01", "") for n in ("300", "600")} <= sweeps
    assert {("method", m, n, "0.01", "") for m in METHOD_NAMES if m != "brute"
            for n in ("300", "600")} <= sweeps
    assert {("clamp", "brute", "600", c, "") for c in ("0.001", "0.01")} <= sweeps
    assert {("mitsuba", "mitsuba", "", "", s) for s in ("4", "16")} <= sweeps
    for r in rows:
        assert 0 < float(r["flip"]) < 1 and float(r["seconds"]) > 0
        assert float(r["rel_rmse_less_noise"]) <= float(r["rel_rmse"])
        assert r["resolution"] == "16x12"
    data = json.loads((assets / "truth.json").read_text())
    truth = data["truths"]["cornell_box"]
    assert truth["spp"] == 64 and truth["cached"] is False and 0 < truth["noise"] < 0.1
    for name in ("truth-flip-time.png", "truth-images.png"):
        assert (assets / name).stat().st_size > 0
    assert main(args) == 0                                   # the truth from the cache
    assert json.loads((assets / "truth.json").read_text())["truths"]["cornell_box"]["cached"]
    # the main bench keeps the truth section
    assert main(["bench", str(SCENES / "cornell_box.toml"), "--quick", "--methods", "wspd",
                 "--growth-vpls", "0", "--peer-rays", "0", "-o", str(page),
                 "--cache", str(cache)]) == 0
    text = page.read_text()
    assert text.count("## Against the path-traced truth") == 1
    assert "run `wspd-cl bench --truth`" not in text and "words of a person" in text

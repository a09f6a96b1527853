"""The README's figures come from the bench: its block is what docs/results/runs.json gives, and
rewriting the block keeps the rest of the page."""
import json

from conftest import ROOT
from wspd_cl.bench.readme_figures import (FIGURES_END, FIGURES_START, comparison_line,
                                          figures_block, figures_source, write_readme_figures)
from wspd_cl.bench.report import kept_block


def test_the_readme_figures_are_the_committed_bench_records():
    readme = ROOT / "README.md"
    runs = figures_source(ROOT / "docs" / "results" / "runs.json")
    block = kept_block(readme, FIGURES_START, FIGURES_END, None)
    assert block == figures_block(json.loads(runs.read_text()), "docs/results.md"), \
        f"README.md's figures block differs from {runs.relative_to(ROOT)}: run " \
        "`python -m wspd_cl.bench.readme_figures` (never edit the block by hand)"
    assert "| lightcuts (error 0.02) |" in block and "wspd-tiles against Lightcuts" in block
    assert len(block.strip().splitlines()) <= 20, "the README's block is a short summary"


def test_the_comparison_lines_say_where_fronts_share_no_error():
    runs = json.loads((ROOT / "docs" / "results" / "runs.json").read_text())
    recs = [r for r in runs["records"] if r["sweep"] == "knob"]
    keys = list(dict.fromkeys((r["scene"], r["vpls"]) for r in recs))
    line = comparison_line(recs, keys, "lightcuts", "wspd-tiles", "x", 4.0)
    assert line.startswith("- x: ") and line.endswith(".") and "Cornell box" in line
    # a method against itself: equal time at every error, one ratio of 1.00 per scene
    same = comparison_line(recs, keys, "lightcuts", "lightcuts", "same", 1.5)
    assert same.count("1.00x") == len(keys) and "1.5x is not reached" in same
    # fronts that share no error: the more accurate method is named
    far = [dict(r, rel_rmse=r["rel_rmse"] * 1e3) if r["method"] == "wspd" else r for r in recs]
    assert "no common error (lightcuts always more accurate)" in comparison_line(
        far, keys, "lightcuts", "wspd", "far", None)
    assert comparison_line(recs, keys, "lightcuts", "no-such-method", "none", None) is None


def test_rewriting_the_block_keeps_the_rest(tmp_path):
    runs = json.loads((ROOT / "docs" / "results" / "runs.json").read_text())
    runs["records"] = [r for r in runs["records"] if r["scene"] == "cornell_box"]
    (tmp_path / "docs" / "results").mkdir(parents=True)
    (tmp_path / "docs" / "results" / "runs.json").write_text(json.dumps(runs))
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nbefore\n{FIGURES_START}\nold figures 1.23x\n{FIGURES_END}\nafter\n")
    assert write_readme_figures(readme, tmp_path / "docs" / "results" / "runs.json")
    text = readme.read_text()
    assert text.startswith("# title\n\nbefore\n" + FIGURES_START) and text.endswith(FIGURES_END + "\nafter\n")
    assert "1.23x" not in text and "Cornell box" in text and "sphere hall" not in text
    once = text
    assert write_readme_figures(readme, tmp_path / "docs" / "results" / "runs.json")
    assert readme.read_text() == once                     # idempotent
    bare = tmp_path / "BARE.md"
    bare.write_text("no block\n")
    assert not write_readme_figures(bare, tmp_path / "docs" / "results" / "runs.json")
    assert bare.read_text() == "no block\n"
    runs["records"] = []
    assert "Not measured yet" in figures_block(runs)

"""Smoke tests of the measurement tools (wspd_cl/tools/): each tool's main at a tiny size (8x8
to 16x16 pixels, a few hundred VPLs, the Cornell box, few knob values) on one PoCL device, its
output's shape and keys checked; the records-only tools on the records the docs cite, their
figures against the pages'; and the docs' commands: every `python -m wspd_cl.tools.NAME` cited
names a tool whose parser takes the cited arguments, and no page cites a script under docs/.
The whole file takes 15 to 25 s on 2 cores (PoCL; most of it the two renders in processes of
their own, the variant builds and the LocalCluster)."""
import csv
import json
import re
import shlex
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, SCENES, pocl_under_test

TOOLS = ROOT / "wspd_cl" / "tools"
CORNELL = str(SCENES / "cornell_box.toml")
PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md"] + sorted((ROOT / "docs").rglob("*.md"))


def tool_names() -> list[str]:
    return sorted(p.stem for p in TOOLS.glob("*.py") if p.stem not in ("__init__", "common"))


def tool(name: str):
    import importlib
    return importlib.import_module(f"wspd_cl.tools.{name}")


@pytest.fixture(scope="module")
def device():
    """One PoCL device for the file: every tool's kernels built once."""
    from wspd_cl.device.opencl import Device
    return Device.open(pocl_under_test())


@pytest.fixture(autouse=True)
def own_cache(tmp_path, monkeypatch):
    """The brute-force references the tools cache go to a temporary folder, not the user's
    (only that cache: $XDG_CACHE_HOME also holds the OpenCL runtimes' compiled kernels)."""
    from wspd_cl.images.cache import ReferenceCache
    monkeypatch.setattr(ReferenceCache, "default_folder", staticmethod(lambda: tmp_path / "refs"))


def test_every_tool_has_a_smoke_test():
    tested = {n.removeprefix("test_") for n in globals() if n.startswith("test_")}
    assert set(tool_names()) <= tested, set(tool_names()) - tested


def test_wspd_tiles_measure(device, tmp_path, capsys):
    rows = tool("wspd_tiles_measure").main(
        ["16", "--vpls", "300", "--scenes", CORNELL, "--runs", "1"], device=device)
    assert len(list((tmp_path / "refs").glob("*.exr"))) == 1       # the reference, cached
    assert [r["method"] for r in rows] == ["lightcuts", "wspd-lit", "wspd-tiles",
                                           "wspd-tiles --no-shared-visibility"]
    assert all(r["scene"] == "cornell_box" and 0 <= r["rel_rmse"] < 0.5 and r["rays"] > 0
               and r["bare_render_s"] > 0 for r in rows)
    assert capsys.readouterr().out.count("| cornell_box |") == 4


def test_slc_measure(device):
    out = tool("slc_measure").main(
        ["8", "--vpls", "300", "--scenes", CORNELL, "--cuts", "8", "--runs", "1",
         "--importance-scenes", CORNELL, "--importance-cuts", "8", "--importance-seeds", "2",
         "--importance-vpls", "300", "--importance-resolution", "8", "--spp", "4",
         "--samples-resolution", "8", "--samples-vpls", "300", "--knob-values", "2"],
        device=device)
    assert list(out) == ["time_split", "importances", "many_samples"]
    (split,) = out["time_split"]
    assert split["cut_size"] == 8 and split["render_s"] > 0 and split["rel_rmse"] >= 0
    (imp,) = out["importances"]
    assert len(imp["bound"]) == len(imp["centre"]) == 2
    assert imp["bound"] != imp["centre"]         # the two kernels are not the same build
    assert [(r["method"], r["knob"]) for r in out["many_samples"]] == [
        ("slc", 4), ("slc", 8), ("lightcuts", 0.005), ("lightcuts", 0.01),
        ("wspd-tiles", 0.005), ("wspd-tiles", 0.01)]


def test_wspd_lit_measure(device):
    out = tool("wspd_lit_measure").main(
        ["16", "--vpls", "300", "--cone-scene", CORNELL, "--scenes", CORNELL, "--errors", "0.02",
         "--runs", "1"], device=device)
    assert [r["method"] for r in out["cones"]] == ["wspd-lit (error 0.02)",
                                                    "lightcuts (error 0.02)", "wspd (eps 0.5)"]
    assert all(0 <= r["median"] <= 180 for r in out["cones"])
    (row,) = out["estimate"]
    assert row["error"] == 0.02 and set(row["coarse"]) == {"render_s", "rel_rmse", "p99", "rays"}
    assert len(row["estimate_over_exact"]) == 3


def test_wspd_tiles_check_measure(device, tmp_path, capsys):
    out = tmp_path / "check.json"
    recs = tool("wspd_tiles_check_measure").main(
        ["16", "300", "0,8", str(out), CORNELL, "--errors", "0.02,0.05"], device=device)
    assert json.loads(out.read_text()) == recs
    assert [(r["method"], r["knob"]) for r in recs] == [
        ("lightcuts", 0.02), ("lightcuts", 0.05), ("tiles-s0", 0.02), ("tiles-s0", 0.05),
        ("tiles-s8", 0.02), ("tiles-s8", 0.05), ("tiles-noshare", 0.02)]
    assert all(r["rel_rmse"] >= 0 and r["rays"] > 0 for r in recs)
    summary = capsys.readouterr().out.split("\nscene  variant")[1].strip().splitlines()
    assert [ln.split()[:2] for ln in summary[1:]] == [
        ["cornell_box", "tiles-s0"], ["cornell_box", "tiles-s8"], ["cornell_box", "tiles-noshare"]]


def test_wspd_tiles_corrections_measure(device, tmp_path, capsys):
    out = tmp_path / "corrections.json"
    recs = tool("wspd_tiles_corrections_measure").main(
        ["16", "300", "1", "corrections=0;corrections=1", str(out), CORNELL], device=device)
    assert json.loads(out.read_text()) == recs
    assert len(recs) == 3 * 3                          # 3 knobs x (Lightcuts + 2 variants)
    assert {r["method"] for r in recs} == {"LC", "corrections=0", "corrections=1"}
    assert all(r["tile_ratio"] > 0 and r["rmse"] >= 0 for r in recs)
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["cornell_box corrections=0",
                                                  "cornell_box corrections=1"]


def test_wspd_tiles_estimate_measure(device):
    out = tool("wspd_tiles_estimate_measure").main(
        [CORNELL, "--resolution", "16", "--vpls", "300"], device=device)
    f = out["cornell_box"]
    assert len(f["estimate_over_ref"]) == 5 and np.all(np.diff(f["estimate_over_ref"]) >= 0)
    assert 0 < f["tiles_top_share"] <= 1 and len(f["top_rays"]) == 2


def test_wspd_tiles_fronts_summary():
    """The floor's speed-ups of docs/notes/2026-12-22-wspd-tiles.md, from its records."""
    notes = ROOT / "docs" / "notes"
    out = tool("wspd_tiles_fronts_summary").main(
        [str(notes / "2026-12-22-visible-floor-0.05.json"),
         str(notes / "2026-12-22-visible-floor-0.1.json")])
    low, high = (out[str(notes / f"2026-12-22-visible-floor-{f}.json")] for f in ("0.05", "0.1"))
    for res, median, worst in ((low, 2.22, 1.06), (high, 2.58, 1.58)):
        v = list(res["rel_rmse"].values())
        assert len(v) == 12
        assert round(float(np.median(v)), 2) == median and round(min(v), 2) == worst
    assert round(low["rel_rmse"]["family_12"], 2) == 2.91
    assert round(high["rel_rmse"]["family_12"], 2) == 5.10


def test_wspd_tiles_heavy_tiles_measure(device):
    out = tool("wspd_tiles_heavy_tiles_measure").main(["300", "16", "2", CORNELL], device=device)
    assert len(out["cornell_box"]["tile_ratios"]) == 2
    assert all(r > 0 for r in out["cornell_box"]["tile_ratios"])
    assert out["cornell_box"]["rays"] > 0


def test_wspd_tiles_knob_at_parity(tmp_path):
    """On a made-up fronts record: the largest knob within 1.2x and within 1.0x of Lightcuts'
    default error; and on the bench's own record, an answer for every setting."""
    path = tmp_path / "fronts.csv"
    head = ["scene", "resolution", "spp", "method", "sweep", "knob", "default", "rel_rmse",
            "rel_err_p99", "render_s"]
    rows = [["s", "96x96", "1", "lightcuts", "knob", "0.02", "True", "0.10", "0.20", "2.0"],
            ["s", "96x96", "1", "wspd-tiles", "knob", "0.04", "False", "0.15", "0.30", "0.5"],
            ["s", "96x96", "1", "wspd-tiles", "knob", "0.02", "True", "0.11", "0.21", "1.0"],
            ["s", "96x96", "1", "wspd-tiles", "knob", "0.01", "False", "0.09", "0.19", "1.5"]]
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows([head] + rows)
    out = tool("wspd_tiles_knob_at_parity").main([str(path)])
    assert out == {("s", "96x96", "1"): {1.2: (0.02, 0.5), 1.0: (0.01, 0.75)}}
    family = ROOT / "docs" / "results" / "fronts-family.csv"
    if family.is_file():
        out = tool("wspd_tiles_knob_at_parity").main([str(family)])
        assert out and all(set(v) == {1.2, 1.0} for v in out.values())


def test_wspd_tiles_seeds512_measure(device, tmp_path):
    out = tmp_path / "seeds512.json"
    recs = tool("wspd_tiles_seeds512_measure").main(
        ["16", "300", "1", "64", str(out), CORNELL, "--variants", "shared_visibility=0"],
        device=device)
    assert json.loads(out.read_text()) == recs
    assert [r["v"] for r in recs] == ["LC", "tiles", "tiles shared_visibility=0"]
    assert all(r["rmse_lo"] <= r["rmse"] <= r["rmse_hi"] for r in recs)


def test_wspd_tiles_seeds_measure(device, tmp_path, capsys):
    out = tmp_path / "seeds.json"
    recs = tool("wspd_tiles_seeds_measure").main(
        ["16", "300", "2", "corrections=0", str(out), CORNELL], device=device)
    assert [(r["seed"], r["v"]) for r in recs] == [(0, "LC"), (0, "corrections=0"),
                                                   (1, "LC"), (1, "corrections=0")]
    capsys.readouterr()
    assert tool("wspd_tiles_seeds_measure").main(["--table", str(out)]) == recs
    table = capsys.readouterr().out.strip().splitlines()
    assert len(table) == 3 and table[2].startswith("| cornell_box |")


def test_wspd_tiles_spp_knob_measure(device, tmp_path):
    out = tmp_path / "spp_knob.json"
    recs = tool("wspd_tiles_spp_knob_measure").main(
        ["8", "300", str(out), CORNELL, "--spps", "1,4", "--thresholds", "0.02,0.01"],
        device=device)
    assert json.loads(out.read_text()) == recs
    assert {r["spp"] for r in recs} == {1, 4}
    assert {r["threshold"] for r in recs} <= {0.02, 0.01}
    assert all(r["lc_rmse"] >= 0 and r["s"] > 0 for r in recs)


def test_wspd_tiles_spp_measure(device, tmp_path):
    out = tmp_path / "spp.json"
    recs = tool("wspd_tiles_spp_measure").main(["8", "300", "4", "1", str(out), CORNELL],
                                               device=device)
    assert json.loads(out.read_text()) == recs
    assert len(recs) == 2 * 3 * 2                      # spp 1 and 4, 3 knobs, 2 methods
    assert {(r["spp"], r["method"]) for r in recs} == {(1, "LC"), (1, "tiles"), (4, "LC"),
                                                       (4, "tiles")}


def test_distributed_measure(device):
    out = tool("distributed_measure").main(
        ["--sizes-only", "--scene", CORNELL, "--sizes", "16x16:300",
         "--methods", "brute,wspd-tiles"], device=device)
    (rows,) = out["sizes"]
    assert [r[0] for r in rows] == ["brute", "wspd-tiles"] and all(len(r) == 9 for r in rows)
    assert float(rows[1][4]) >= float(rows[0][4])       # wspd-tiles ships structures


def test_distributed_measure_timings(device):
    """The timings on a LocalCluster of one worker (the images checked identical inside)."""
    pytest.importorskip("distributed")
    out = tool("distributed_measure").main(
        ["--timings-only", "--scene", CORNELL, "--timing", "8x8:200", "--methods", "brute",
         "--workers", "1"], device=device)
    (row,) = out["timings"]
    assert row[0] == "brute" and len(row) == 2 + 1 + 3


def test_surface_measure(tmp_path):
    """This checkout against itself (--base-dir): two renders, each a process of its own."""
    rows = tool("surface_measure").main(
        ["--base-dir", str(ROOT), "--repeat", "1", "--warm-ups", "0", "--scenes", CORNELL,
         "--vpls", "200", "--resolution", "8x8", "--method", "brute"])
    (row,) = rows
    assert row["same"] and set(row["parts"]) == {"base", "this"}
    assert all(row["total"][k] > 0 for k in ("base", "this"))


def test_surface_measure_extracts_a_commit(tmp_path):
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    base = tool("surface_measure").base_checkout(ROOT, "HEAD", tmp_path / "base")
    assert (base / "wspd_cl" / "__init__.py").is_file() and (base / "kernels").is_dir()


def test_surface_measure_truth(device):
    """--truth at 8x8 and 4 spp, where Mitsuba's vectorised variant runs (as the truth tests)."""
    pytest.importorskip("mitsuba")
    from wspd_cl.truth.mitsuba import choose_variant
    if choose_variant()[0] == "scalar_rgb":
        pytest.skip("needs Mitsuba's vectorised variant (llvm_ad_rgb) to render in seconds")
    from wspd_cl.methods import DEFAULT_METHOD
    rows = tool("surface_measure").main(
        ["--truth", "--spp", "4", "--vpls", "200", "--resolution", "8x8", "--gather", "1"],
        device=device)
    assert [(r["bounces"], r["method"]) for r in rows] == [
        (0, "brute"), (0, DEFAULT_METHOD), (2, "brute"), (2, DEFAULT_METHOD)]
    assert all(r["full"]["relative_rmse"] >= 0 and 0 <= r["missing"] < 1 for r in rows)


def test_a_tool_runs_as_a_module(tmp_path):
    """`python -m wspd_cl.tools.NAME`, as the docs cite them."""
    r = subprocess.run([sys.executable, "-m", "wspd_cl.tools.wspd_tiles_seeds_measure", "--help"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0 and "usage: python -m wspd_cl.tools.wspd_tiles_seeds_measure" in r.stdout


def snippets(text: str) -> list[str]:
    """The code of a page: each line of its code blocks (a line ending in a backslash joined to
    the next) and each inline code span (its line breaks as spaces)."""
    blocks = re.findall(r"```[a-z]*\n(.*?)```", text, re.S)
    lines = [ln for b in blocks for ln in b.replace("\\\n", " ").splitlines()]
    inline = re.findall(r"`([^`]+)`", re.sub(r"```.*?```", "", text, flags=re.S))
    return lines + [s.replace("\n", " ") for s in inline]


def cited_commands() -> list[tuple[str, str, list[str]]]:
    """(page, tool, arguments) of every `python -m wspd_cl.tools.NAME ARGS` the pages cite (an
    environment assignment before it is allowed; placeholders such as OUT.json and SCENES stand
    for files, a trailing "..." for more of them; NAME in capitals is no command)."""
    out = []
    for page in PAGES:
        for code in snippets(page.read_text()):
            for part in re.split(r"(?=python -m wspd_cl\.tools\.)", code):
                m = re.match(r"python -m wspd_cl\.tools\.(\w+)(.*)", part)
                if m is None or m.group(1).isupper():
                    continue
                args = []
                for a in shlex.split(m.group(2), comments=True):
                    if a in ("&&", "|", ";", ")"):
                        break
                    if a != "...":
                        args.append(a)
                out.append((str(page.relative_to(ROOT)), m.group(1), args))
    return out


def test_the_pages_cite_no_script_in_docs():
    assert sorted(p.name for p in (ROOT / "docs").rglob("*.py")) == []
    cited = [f"{p.relative_to(ROOT)}: {m}" for p in PAGES
             for m in re.findall(r"docs/\w+\.py", p.read_text())]
    assert cited == []


def test_the_cited_tool_commands_parse():
    """Each cited command names a tool, and the tool's parser takes its arguments."""
    commands = cited_commands()
    assert len(commands) >= 15
    wrong = []
    for page, name, args in commands:
        if name not in tool_names():
            wrong.append(f"{page}: no tool {name}")
            continue
        if args[:1] == ["--table"]:            # wspd_tiles_seeds_measure's other form
            continue
        try:
            tool(name).parser().parse_args(args)
        except SystemExit:
            wrong.append(f"{page}: {name} {' '.join(args)}")
    assert wrong == []

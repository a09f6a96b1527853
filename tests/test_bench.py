"""`wspd-cl bench`: the quick pipeline end to end (files and columns, not timings), the reference
cache, and the analysis of the results page against exact cases."""
import csv
import json
import math

import numpy as np
import pytest

from conftest import ROOT, SCENES, exit_code, messages
from scenes_util import occluder_scene
from wspd_cl.bench.analysis import equal_error_ratios, front, growth_exponents, time_at_error
from wspd_cl.base.settings import RenderSettings
from wspd_cl.images.cache import ReferenceCache
from wspd_cl.base.errors import UserError
from wspd_cl.bench.devices_section import DEVICES_COLUMNS
from wspd_cl.bench.plan import QUICK_PLAN
from wspd_cl.bench.records import CSV_COLUMNS, STABILITY_COLUMNS
from wspd_cl.bench.report import DISCUSSION_END, DISCUSSION_START
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.cli import main
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.images.files import read_image
from wspd_cl.methods import METHOD_NAMES
from wspd_cl.tracing.vpls import generate_vpls

BUNDLED = ("cornell_box", "sphere_hall", "lamp_city", "gallery")


def _rows(path):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def test_quick_bench_writes_page_charts_csv_json(tmp_path):
    page, cache = tmp_path / "results.md", tmp_path / "cache"
    assert main(["bench", "--quick", "-o", str(page), "--cache", str(cache)]) == 0
    assets = tmp_path / "results"
    header, rows = _rows(assets / "runs.csv")
    assert header == CSV_COLUMNS
    data = json.loads((assets / "runs.json").read_text())
    assert len(data["records"]) == len(rows) and data["meta"]["plan"]["vpls"] == list(QUICK_PLAN.vpls)
    for scene in BUNDLED:
        knob = [r for r in rows if r["scene"] == scene and r["sweep"] == "knob"]
        expect = [(m, k) for m in METHOD_NAMES for k in QUICK_PLAN.knobs(m)]
        assert [(r["method"], float(r["knob"]) if r["knob"] else None) for r in knob] == expect
        growth = [r for r in rows if r["scene"] == scene and r["sweep"] == "growth"]
        assert sorted((int(r["vpls"]), r["method"]) for r in growth) == \
            sorted((n, m) for n in QUICK_PLAN.growth_vpls for m in METHOD_NAMES)
        assert (assets / f"maps-{scene}.png").is_file()
    for r in rows:
        assert r["reference_cached"] == "False"
        rmse, p99, share = float(r["rel_rmse"]), float(r["rel_err_p99"]), float(r["shadow_ray_share"])
        assert math.isfinite(rmse) and math.isfinite(p99) and 0 <= share <= 1
        assert (rmse == 0) == (r["method"] == "brute")      # only brute force is the reference
        assert float(r["render_s"]) > 0 and float(r["speedup"]) > 0
        assert float(r["shadow_rays_per_pixel"]) > 0 and r["device"]
        if r["method"] == "brute":
            assert int(r["clusters_max"]) == int(r["vpls"])
    assert [p["scene"] for p in data["peers"]] == list(BUNDLED)
    for p in data["peers"]:
        assert {r["rays"] for r in p["rows"]} == {"renderer", "random", "camera"}
        assert all(r["mrays_per_s"] > 0 and r["agreement"] > 0.999 for r in p["rows"])
    text = page.read_text()
    for name in ("error-time-rmse.png", "error-time-p99.png", "rays-error.png", "growth.png",
                 "runs.csv", "runs.json", *(f"maps-{s}.png" for s in BUNDLED),
                 *(f"equal-time-{s}.png" for s in BUNDLED)):
        assert f"results/{name}" in text
        if name.endswith(".png"):
            assert read_image(assets / name).shape[2] == 3
    for heading in ("## At the defaults", "Is WSPD ≥ 4× faster than Lightcuts",
                    "Does WSPD beat its octree-cut ablation", "cost grow", "Embree",
                    "Is Stochastic Lightcuts faster than Lightcuts",
                    "Is the default method (wspd-tiles) faster than Stochastic Lightcuts",
                    "## Noise at equal render time"):
        assert heading in text
    # the equal-time pictures: the default's default beside the slc run of the nearest time
    for scene in BUNDLED:
        knob = [r for r in rows if r["scene"] == scene and r["sweep"] == "knob"]
        default = next(r for r in knob if r["method"] == "wspd-tiles" and r["default"] == "True")
        slc = [r for r in knob if r["method"] == "slc"]
        near = min(slc, key=lambda r: abs(math.log(float(r["render_s"]) / float(default["render_s"]))))
        assert f"slc cut_size {float(near['knob']):g}: {float(near['render_s']):.2f} s" in text
    assert len(list(cache.glob("*.exr"))) == len(BUNDLED) * (1 + len(QUICK_PLAN.growth_vpls))

    # a second run takes the references from the cache and keeps the hand-written discussion
    before = {(r["scene"], r["sweep"], r["vpls"]): r for r in rows if r["method"] == "brute"}
    start, end = text.index(DISCUSSION_START), text.index(DISCUSSION_END)
    page.write_text(text[:start + len(DISCUSSION_START)] + "\nwords of a person\n" + text[end:])
    assert main(["bench", str(SCENES / "cornell_box.toml"), "--quick", "--methods", "wspd",
                 "--growth-vpls", "0", "--peer-rays", "0", "-o", str(page),
                 "--cache", str(cache)]) == 0
    assert "\nwords of a person\n" in page.read_text()
    _, rows = _rows(assets / "runs.csv")
    assert {r["method"] for r in rows} == {"brute", "wspd"} and {r["sweep"] for r in rows} == {"knob"}
    brute = next(r for r in rows if r["method"] == "brute")
    assert brute["reference_cached"] == "True"
    assert brute["render_s"] == before[("cornell_box", "knob", brute["vpls"])]["render_s"]
    assert not (assets / "growth.png").exists() and not (assets / "maps-lamp_city.png").exists()
    assert (assets / "maps-cornell_box.png").is_file()

    # --stress writes the stability section and keeps the rest of the page ...
    stress = [str(SCENES / "stress" / f"{c}.toml") for c in ("one_vpl", "slat_comb")]
    assert main(["bench", "--stress", *stress, "-o", str(page), "--cache", str(cache)]) == 0
    text = page.read_text()
    assert "\nwords of a person\n" in text and "## At the defaults" in text
    assert "## Stability: where the methods fail" in text and "results/worst-cases.png" in text
    header, rows = _rows(assets / "stability.csv")
    assert header == STABILITY_COLUMNS
    assert sorted((r["scene"], r["method"]) for r in rows) == \
        sorted((c, m) for c in ("one_vpl", "slat_comb") for m in METHOD_NAMES)
    assert all(r["finite"] == r["nonnegative"] == "True" for r in rows)
    assert all(float(r["rel_rmse"]) <= 1e-5 for r in rows if r["scene"] == "one_vpl")   # exact
    assert read_image(assets / "worst-cases.png").shape[2] == 3
    # ... and the main bench keeps it
    assert main(["bench", str(SCENES / "cornell_box.toml"), "--quick", "--methods", "lightcuts",
                 "--growth-vpls", "0", "--peer-rays", "0", "-o", str(page),
                 "--cache", str(cache)]) == 0
    text = page.read_text()
    assert "| slat_comb |" in text and "\nwords of a person\n" in text
    assert (assets / "worst-cases.png").is_file()

    # --devices writes the devices section, keeps the rest, and the other benches keep it
    assert main(["bench", "--devices", str(SCENES / "cornell_box.toml"), "--quick", "--vpls",
                 "300", "--resolution", "16x12", "--peer-rays", "4096", "-o", str(page)]) == 0
    text = page.read_text()
    assert "Kernel build" in text and "run `wspd-cl bench --devices`" not in text
    assert "| slat_comb |" in text and "\nwords of a person\n" in text
    if len(_infos_default_first()) > 1:       # runs on several devices share the first G-buffer
        assert "A device alone traces its own camera rays" in text
    header, rows = _rows(assets / "devices.csv")
    assert header == DEVICES_COLUMNS
    data = json.loads((assets / "devices.json").read_text())
    devices = [d["device"] for d in data["meta"]["devices"]]
    assert devices == [d.name for d in [Device.open(i) for i in _infos_default_first()]]
    sets = devices + ([" + ".join(devices)] if len(devices) > 1 else [])
    assert sorted((r["method"], r["device"]) for r in rows) == \
        sorted((m, d) for m in METHOD_NAMES for d in sets)
    for r in rows:
        assert float(r["render_s"]) > 0 and r["resolution"] == "16x12" and r["vpls"] == "300"
        assert float(r["rel_rmse_vs_first_device"]) <= 1e-3        # the same image everywhere
        assert int(r["pixels_differing"]) * 100 <= 16 * 12
        shares = [float(x.rsplit("=", 1)[1]) for x in r["pixel_share"].split("; ")]
        # (each share is written with 3 decimals)
        assert len(shares) == int(r["n_devices"]) and abs(sum(shares) - 1) <= 5e-4 * len(shares)
    assert [b["device"] for b in data["builds"]] == devices
    kernel_files = len(list((ROOT / "kernels").glob("*.cl")))
    assert all(b["files"] == kernel_files and b["cold_build_s"] > 0 for b in data["builds"])
    assert sorted(r["device"] for r in data["rays"]) == sorted(devices)
    assert all(r["mrays_per_s"] > 0 and r["rays"] == 4096 for r in data["rays"])
    assert main(["bench", "--stress", stress[0], "-o", str(page), "--cache", str(cache)]) == 0
    assert main(["bench", str(SCENES / "cornell_box.toml"), "--quick", "--methods", "wspd",
                 "--growth-vpls", "0", "--peer-rays", "0", "-o", str(page),
                 "--cache", str(cache)]) == 0
    text = page.read_text()
    assert "Kernel build" in text and "run `wspd-cl bench --devices`" not in text
    assert ("All devices together" in text) == (len(devices) > 1)
    assert text.count("## Devices") == 1 and "## Stability" in text


def test_samples_bench_writes_its_section_and_keeps_the_rest(tmp_path):
    from wspd_cl.bench.samples import QUICK_SAMPLES_PLAN, SAMPLES_COLUMNS
    page, cache = tmp_path / "results.md", tmp_path / "cache"
    page.write_text("# Results\n\n<!-- discussion: hand-written, kept when wspd-cl bench "
                    "regenerates this page -->\nwords of a person\n<!-- /discussion -->\n")
    assert main(["bench", "--samples", "--quick", "--methods", "lightcuts,wspd-tiles",
                 str(SCENES / "cornell_box.toml"), "-o", str(page), "--cache", str(cache)]) == 0
    text = page.read_text()
    assert "## Samples per pixel" in text and "\nwords of a person\n" in text
    assert "### Equal error at 4 spp" in text
    assets = tmp_path / "results"
    header, rows = _rows(assets / "samples.csv")
    assert header == SAMPLES_COLUMNS
    # every method at every spp at its default, brute force as the reference at each spp
    measured = [r for r in rows if r["sweep"] != "timing"]
    defaults = {(r["method"], int(r["spp"])) for r in measured
                if r["default"] == "True" or r["method"] == "brute"}
    assert defaults == {(m, n) for m in ("brute", "lightcuts", "wspd-tiles")
                        for n in QUICK_SAMPLES_PLAN.spp}
    # ... and timed at the timing resolution, without a reference
    timing = [r for r in rows if r["sweep"] == "timing"]
    assert sorted((r["method"], int(r["spp"])) for r in timing) == sorted(
        (m, n) for n in QUICK_SAMPLES_PLAN.timing_spp for m in ("lightcuts", "wspd-tiles"))
    w, h = QUICK_SAMPLES_PLAN.timing_resolution
    assert all(float(r["render_s"]) > 0 and r["resolution"] == f"{w}x{h}" and r["rel_rmse"] == ""
               for r in timing)
    # the fronts: every knob at front_spp
    knobs = [(r["method"], float(r["knob"])) for r in rows
             if r["sweep"] == "knob" and r["method"] != "brute"]
    assert sorted(knobs) == sorted((m, k) for m in ("lightcuts", "wspd-tiles")
                                   for k in QUICK_PLAN.knobs(m))
    for r in measured:      # errors against brute force at the same spp: 0 for brute itself
        assert (float(r["rel_rmse"]) == 0) == (r["method"] == "brute")
        assert r["resolution"] == "12x12" and int(r["vpls"]) == QUICK_SAMPLES_PLAN.vpls
    assert read_image(assets / "samples-edges.png").shape[2] == 3
    assert (assets / "samples-front-rmse.png").is_file()
    # the main bench keeps the section, before the discussion
    assert main(["bench", str(SCENES / "cornell_box.toml"), "--quick", "--methods", "lightcuts",
                 "--growth-vpls", "0", "--peer-rays", "0", "-o", str(page),
                 "--cache", str(cache)]) == 0
    text = page.read_text()
    assert text.count("## Samples per pixel") == 1 and "### Equal error at 4 spp" in text
    assert text.index("## Samples per pixel") < text.index("words of a person")


def _infos_default_first():
    from wspd_cl.device.opencl import default_device, list_devices
    infos = [i for i in list_devices() if i.usability.usable]
    first = default_device(infos)
    return [first] + [i for i in infos if i is not first]


@pytest.mark.parametrize("args, message", [
    (["--methods", "brute,fast"], "unknown method 'fast'"),
    (["--cache", "x", "--no-cache"], "exclude each other"),
    (["-o", "r.txt"], "unsupported file type"),
    (["--resolution", "100000x100000"], "larger than 8192x8192"),
    (["--vpls", "0"], "must be >= 1"),
    (["--eps", "nan"], "must be finite"),
    (["no_such_scene.toml"], "no_such_scene.toml"),
    (["--devices", "--stress"], "exclude each other"),
    (["--devices", "--vpls", "10", "20"], "one --vpls count"),
    (["--devices", "--device", "nosuchdevice,pocl"], "no such OpenCL device"),
    (["--devices", "--eps", "0.3", "--no-cache"], "--eps, --no-cache do not apply"),
    (["--truth", "--stress"], "--stress and --truth exclude each other"),
    (["--truth-spp", "64"], "--truth-spp applies to --truth and --samples only"),
    (["--samples", "--stress"], "--stress and --samples exclude each other"),
    (["--samples", "--vpls", "10", "20"], "--samples takes one --vpls count"),
    (["--samples", "--growth-vpls", "10"], "--growth-vpls do not apply"),
    (["--truth", "--truth-spp", "3"], "--truth-spp 3: use an even count"),
    (["--truth", "--eps", "0.3", "--repeat", "2"], "--eps, --repeat do not apply"),
    (["--family", "--stress"], "--stress and --family exclude each other"),
    (["--family", "--resolutions"], "--family and --resolutions exclude each other"),
    (["--family", "--resolution", "64x64"], "--resolution do not apply"),
    (["--resolutions", "--vpls", "10", "20"], "--resolutions takes one --vpls count"),
    (["--resolutions", "16x16", "--sampled-points", "0"], "must be >= 1"),
    (["--resolutions", "16x16", "24x24", "--sampled-points", "577"],
     "--sampled-points 577: more than the largest image's 576 gather points"),
    (["--resolutions", "100000x100000"], "larger than 8192x8192"),
    (["--sampled-points", "10"], "--sampled-points applies to --resolutions and --family only"),
])
def test_bench_bad_input_one_line_exit_2(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert exit_code(["bench", "-o", "r.md", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(messages(err)) == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_plan_knobs_and_parameters_follow_the_registry():
    from wspd_cl.methods import METHODS, make_method
    for name, spec in METHODS.items():
        knobs = QUICK_PLAN.knobs(name)
        if spec.knob is None:
            assert knobs == [None]
            continue
        assert spec.knob_default in knobs and knobs == sorted(knobs)
        for knob in knobs:       # every parameter the plan passes is one the method takes
            params = QUICK_PLAN.method_params(name, knob)
            assert params[spec.knob] == knob and set(params) <= set(spec.param_names)
            make_method(name, **params)


def test_reference_cache_round_trip_and_keys(tmp_path):
    scene = occluder_scene()
    dev = Device.open(select_device(None))
    dscene = upload_scene(dev, scene, build_bvh(scene.triangles))
    vpls, _ = generate_vpls(dscene, RenderSettings(vpl_count=50, max_bounces=1, seed=0))
    other, _ = generate_vpls(dscene, RenderSettings(vpl_count=50, max_bounces=1, seed=1))
    key = ReferenceCache.key(scene, vpls, (8, 8), 0.01, dev)
    assert key == ReferenceCache.key(scene, vpls, (8, 8), 0.01, dev)
    assert len({key, ReferenceCache.key(scene, other, (8, 8), 0.01, dev),
                ReferenceCache.key(scene, vpls, (8, 9), 0.01, dev),
                ReferenceCache.key(scene, vpls, (8, 8), 0.02, dev)}) == 4
    cache = ReferenceCache(tmp_path)
    assert cache.load(key) is None
    image = np.random.default_rng(0).random((8, 8, 3)).astype(np.float32)
    cache.store(key, image, {"render_s": 1.5})
    got, stats = cache.load(key)
    assert np.array_equal(got, image) and stats == {"render_s": 1.5}
    (tmp_path / f"{key}.json").write_text("{not json")
    assert cache.load(key) is None                       # a damaged entry is rendered again
    assert ReferenceCache(None).load(key) is None


def test_front_and_time_at_error():
    pts = [(1.0, 0.1), (2.0, 0.05), (3.0, 0.08), (4.0, 0.01), (8.0, 0.01)]
    assert front(pts) == [(1.0, 0.1), (2.0, 0.05), (4.0, 0.01)]
    for t, e in front(pts):
        assert time_at_error(pts, e) == pytest.approx(t)
    assert time_at_error(pts, 0.2) is None and time_at_error(pts, 0.005) is None
    # log-log interpolation: halfway in log error is halfway in log time
    assert time_at_error(pts, math.sqrt(0.05 * 0.01)) == pytest.approx(math.sqrt(2.0 * 4.0))
    errs = np.geomspace(0.01, 0.1, 20)
    times = [time_at_error(pts, e) for e in errs]
    assert all(a >= b for a, b in zip(times, times[1:]))   # less error never costs less time


def _rec(method, t, e, scene="s"):
    return {"sweep": "knob", "scene": scene, "vpls": 10, "method": method, "render_s": t,
            "rel_rmse": e}


def test_equal_error_ratio_of_a_slower_copy_is_its_slowdown():
    curve = [(0.5, 0.2), (1.0, 0.05), (3.0, 0.01)]
    recs = [_rec("a", 2.5 * t, e) for t, e in curve] + [_rec("b", t, e) for t, e in curve]
    ratios = equal_error_ratios(recs, "a", "b", "rel_rmse")
    assert len(ratios) == 4 and all(r["ratio"] == pytest.approx(2.5) for r in ratios)
    assert ratios[0]["error"] == pytest.approx(0.01) and ratios[-1]["error"] == pytest.approx(0.2)
    disjoint = [_rec("a", t, 10 * e) for t, e in curve] + [_rec("b", t, e / 10) for t, e in curve]
    assert equal_error_ratios(disjoint, "a", "b", "rel_rmse") == []


def test_growth_exponents_of_power_laws():
    recs = [{"sweep": "growth", "scene": "s", "method": m, "vpls": n, "render_s": c * n ** k,
             "build_s": 0.0 if m == "brute" else 1e-6 * n * math.log(n)}
            for m, c, k in (("brute", 1e-5, 1.0), ("wspd", 1e-3, 0.3)) for n in (1e3, 1e4, 1e5, 1e6)]
    got = {e["method"]: e for e in growth_exponents(recs)}
    assert got["brute"]["render_exponent"] == pytest.approx(1.0)
    assert got["wspd"]["render_exponent"] == pytest.approx(0.3)
    assert got["brute"]["build_exponent"] is None
    assert 1.0 < got["wspd"]["build_exponent"] < 1.2          # n log n


def test_differing_pixels_counts_pixels_beyond_the_tolerance():
    from wspd_cl.bench.cross_device import differing_pixels
    rng = np.random.default_rng(0)
    ref = rng.random((6, 5, 3)).astype(np.float32)
    img = ref.copy()
    assert differing_pixels(img, ref) == 0
    img[2, 3, 1] += 2e-3 * ref.max()                       # beyond 1e-3 of the maximum
    img[4, 0, 2] += 0.5e-3 * ref.max()                     # within it
    assert differing_pixels(img, ref) == 1
    assert differing_pixels(np.zeros_like(ref), np.zeros_like(ref)) == 0
    img[0, 0, 0] = np.nan                                  # not finite: differing
    assert differing_pixels(img, ref) == 2


def test_device_labels_are_short_and_distinct():
    from wspd_cl.bench.cross_device import device_labels
    from wspd_cl.device.opencl import DeviceInfo
    infos = [DeviceInfo("0:0", "Portable Computing Language", "cpu", "CPU", None),
             DeviceInfo("1:0", "NVIDIA CUDA", "H100", "GPU", None),
             DeviceInfo("1:1", "NVIDIA CUDA", "H100", "GPU", None),
             DeviceInfo("1:2", "NVIDIA CUDA", "A10", "GPU", None)]
    assert device_labels(infos) == ["PoCL", "NVIDIA CUDA: H100 (1:0)", "NVIDIA CUDA: H100 (1:1)",
                                    "NVIDIA CUDA: A10"]
    assert device_labels(infos[:2]) == ["PoCL", "NVIDIA CUDA"]


@pytest.mark.parametrize("mode", ["--resolutions", "--family"])
def test_fronts_bench_writes_its_section_with_sampled_references(tmp_path, mode):
    """bench --resolutions / --family --quick: every compared method swept at every setting of
    the quick plan, against a whole reference up to its sampled-pixel count and a sampled one
    above (errors with intervals around them), the section written and the rest kept."""
    from wspd_cl.bench.fronts import (FRONT_COLUMNS, QUICK_FAMILY_PLAN, QUICK_RESOLUTIONS_PLAN,
                                      speedups)
    plan = QUICK_FAMILY_PLAN if mode == "--family" else QUICK_RESOLUTIONS_PLAN
    page, cache = tmp_path / "results.md", tmp_path / "cache"
    page.write_text("# Results\n\n<!-- discussion: hand-written, kept when wspd-cl bench "
                    "regenerates this page -->\nwords of a person\n<!-- /discussion -->\n")
    scenes = ([SCENES / "family" / "family_00.toml", SCENES / "family" / "family_02.toml"]
              if mode == "--family" else [SCENES / "cornell_box.toml"])
    assert main(["bench", mode, "--quick", *map(str, scenes), "-o", str(page),
                 "--cache", str(cache)]) == 0
    text = page.read_text()
    title = "## Scene family" if mode == "--family" else "## Resolutions"
    assert title in text and "\nwords of a person\n" in text and "median speed-up" in text
    kind = mode[2:]
    header, rows = _rows(tmp_path / "results" / f"fronts-{kind}.csv")
    assert header == FRONT_COLUMNS
    assert (tmp_path / "results" / f"fronts-{kind}.png").is_file()
    for w, h, spp in plan.settings:
        mine = [r for r in rows if r["resolution"] == f"{w}x{h}" and int(r["spp"]) == spp]
        assert {r["method"] for r in mine} == {"brute", *plan.methods}
        sampled = w * h * spp > plan.sampled_points
        for r in mine:
            assert int(r["reference_pixels"]) == (plan.sampled_points // spp if sampled else 0)
            lo, hi, v = (float(r[k]) for k in ("rel_rmse_low", "rel_rmse_high", "rel_rmse"))
            assert lo <= v <= hi and (lo < hi) == (sampled and v > 0)
            assert (v == 0) == (r["method"] == "brute")
    records = [{**r, "spp": int(r["spp"]), "render_s": float(r["render_s"]),
                "rel_rmse": float(r["rel_rmse"]), "vpls": int(r["vpls"]),
                "default": r["default"] == "True"} for r in rows]
    assert speedups(records, "lightcuts", "rel_rmse", "render_s")       # some level both reach
    if mode == "--resolutions":        # the README's figures: the largest images' records
        from wspd_cl.bench.readme_figures import FIGURES_END, FIGURES_START, write_readme_figures
        readme = tmp_path / "README.md"
        readme.write_text(f"{FIGURES_START}\nold\n{FIGURES_END}\n")
        (tmp_path / "results" / "runs.json").write_text("{}")        # not read: fronts' are
        assert write_readme_figures(readme, tmp_path / "results" / "runs.json")
        w, h, _ = plan.settings[-1]
        text = readme.read_text()
        assert f"{w}x{h} pixels" in text and f"estimated on {plan.sampled_points} " in text
        assert "wspd-tiles against Lightcuts" in text


def test_fronts_bench_refuses_an_image_the_device_cannot_hold_before_rendering(
        tmp_path, capsys, monkeypatch):
    from wspd_cl.device.opencl import Device

    def small(self, nbytes, largest, what):
        if nbytes > 4_000_000:
            raise UserError(f"{what} needs {nbytes} bytes; the device has 4000000")
    monkeypatch.setattr(Device, "check_fits", small)
    monkeypatch.chdir(tmp_path)
    assert exit_code(["bench", "--resolutions", "16x16", "512x512", "--quick",
                      str(SCENES / "cornell_box.toml"), "-o", "r.md", "--no-cache"]) == 2
    err = capsys.readouterr().err
    assert "--resolution 512x512" in err and len(messages(err)) == 1
    assert "brute" not in err and list(tmp_path.iterdir()) == []

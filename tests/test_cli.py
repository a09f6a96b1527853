"""The `wspd-cl` command end to end, and its handling of bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import SCENES, exit_code, messages, pocl_under_test
from wspd_cl.cli import main
from wspd_cl.base.errors import UserError
from wspd_cl.images.files import read_image

CORNELL = str(SCENES / "cornell_box.toml")


def run_cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "wspd_cl", *args], capture_output=True,
                          text=True, env=env, timeout=300)


def test_render_cornell_box_end_to_end(tmp_path):
    exr, png, stats = tmp_path / "c.exr", tmp_path / "c.png", tmp_path / "s.json"
    vpls = tmp_path / "v.npz"
    r = run_cli("render", CORNELL, "-o", str(exr), "--resolution", "48x40", "--vpls", "300",
                "--stats", str(stats), "--save-vpls", str(vpls))
    assert r.returncode == 0, r.stderr
    img = read_image(exr)
    assert img.shape == (40, 48, 3) and img.dtype == np.float32
    assert np.isfinite(img).all() and img.mean() > 0.01
    left, right = img[:, :24], img[:, 24:]
    # red wall on the left, green wall on the right
    assert (left[..., 0] - left[..., 1]).mean() > (right[..., 0] - right[..., 1]).mean() + 0.02
    assert (right[..., 1] - right[..., 0]).mean() > (left[..., 1] - left[..., 0]).mean() + 0.02
    s = json.loads(stats.read_text())
    for key in ("scene", "method", "device", "resolution", "vpls", "scene_load_s", "bvh_build_s",
                "vpl_generation_s", "render_s", "render_kernel_s", "shadow_rays",
                "shadow_rays_per_pixel"):
        assert key in s
    assert s["vpls"] == 300 and s["resolution"] == [48, 40] and s["method"] == "wspd-tiles"
    assert 0 < s["shadow_rays_per_pixel"] <= 2 * 300       # the default: wspd-tiles, two passes
    assert s["shadow_rays"] == pytest.approx(s["shadow_rays_per_pixel"] * 48 * 40)
    # the same VPL set gives the same image; PNG is 8-bit sRGB of the same size
    r = run_cli("render", CORNELL, "-o", str(png), "--resolution", "48x40", "--load-vpls", str(vpls),
                "--quiet")
    assert r.returncode == 0 and messages(r.stderr) == []
    png_img = read_image(png)
    assert png_img.shape == (40, 48, 3)
    srgb = np.where(np.clip(img, 0, 1) <= 0.0031308, 12.92 * np.clip(img, 0, 1),
                    1.055 * np.clip(img, 0, 1) ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(png_img, srgb, atol=1.01 / 255)


def test_help_documents_every_option():
    from wspd_cl.cli import COMMANDS, build_parser
    from wspd_cl.methods import METHODS
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        for action in p._actions:
            assert action.help and len(action.help) > 10, (name, action.option_strings)
    r = run_cli("render", "--help")
    assert r.returncode == 0
    for opt in ("--method", "--vpls", "--resolution", "--seed", "--clamp", "--device", "--eps",
                "--save-vpls", "--load-vpls", "--stats", "--quiet", "--max-bounces", "--exposure",
                "--cluster-map", "wspd", "octree-cut", "brute"):
        assert opt in r.stdout
    assert run_cli("--help").returncode == 0
    assert list(sub.choices) == list(COMMANDS)
    method_help = next(a for a in sub.choices["render"]._actions if a.dest == "method").help
    assert all(f"{name}: {spec.summary}" in method_help for name, spec in METHODS.items())


def test_devices_lists_specs(capsys):
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "0:0" in out and "[default]" in out


def test_bare_mesh_renders(tmp_path):
    import trimesh
    from trimesh.visual.material import PBRMaterial
    scene = trimesh.Scene()
    floor = trimesh.creation.box(extents=[4, 0.1, 4])
    lamp = trimesh.creation.box(extents=[0.5, 0.05, 0.5], transform=trimesh.transformations.translation_matrix([0, 2, 0]))
    lamp.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(emissiveFactor=[5, 5, 5]))
    scene.add_geometry(floor)
    scene.add_geometry(lamp)
    scene.export(tmp_path / "m.glb")
    out = tmp_path / "m.exr"
    assert main(["render", str(tmp_path / "m.glb"), "-o", str(out), "--resolution", "16x16",
                 "--vpls", "64", "--method", "brute", "-q"]) == 0
    image = read_image(out)
    # the camera the loader places sees the floor the lamp lights (the lamp's faces are thinner
    # than a pixel), and the file is the image a Python render of the same scene gives
    from wspd_cl.base.settings import RenderSettings
    from wspd_cl.device.opencl import Device, select_device
    from wspd_cl.methods import make_method
    from wspd_cl.pipeline.render import render
    from wspd_cl.scene.loader import load_scene
    loaded = load_scene(tmp_path / "m.glb")
    assert loaded.emission.max() == 5.0
    assert (image.max(axis=2) > 0).sum() >= 10
    ref = render(loaded, Device.open(select_device(None)), make_method("brute"),
                 RenderSettings(vpl_count=64, resolution=(16, 16)))
    np.testing.assert_array_equal(image, ref.image)


BAD_ARGS = {
    "missing scene": (["render", "nope.toml"], "scene file not found"),
    "zero vpls": (["render", CORNELL, "--vpls", "0"], "--vpls"),
    "negative resolution": (["render", CORNELL, "--resolution", "-4x4"], "--resolution"),
    "malformed resolution": (["render", CORNELL, "--resolution", "big"], "--resolution"),
    "nan clamp": (["render", CORNELL, "--clamp", "nan"], "--clamp"),
    "unknown device": (["render", CORNELL, "--device", "no-such-device"], "--device no-such-device"),
    "unknown method": (["render", CORNELL, "--method", "magic"], "--method"),
    "absurd vpls": (["render", CORNELL, "--vpls", "2000000000"], "GiB of device memory"),
    "absurd resolution": (["render", CORNELL, "--resolution", "100000x100000"], "larger than"),
    "zero spp": (["render", CORNELL, "--spp", "0"], "--spp"),
    "negative spp": (["render", CORNELL, "--spp", "-4"], "--spp"),
    "fractional spp": (["render", CORNELL, "--spp", "2.5"], "--spp"),
    "spp above the cap": (["render", CORNELL, "--spp", "257"], "--spp"),
    "gather points beyond memory": (["render", CORNELL, "--resolution", "8192x8192", "--spp",
                                     "256"], "--resolution 8192x8192 at --spp 256"),
    "gather points beyond device memory": (["render", CORNELL, "--resolution", "4096x4096",
                                            "--spp", "64"], "GiB of device memory"),
    "eps zero": (["render", CORNELL, "--method", "wspd", "--eps", "0"], "--eps"),
    "eps nan": (["render", CORNELL, "--method", "wspd", "--eps", "nan"], "--eps"),
    "eps negative": (["render", CORNELL, "--method", "octree-cut", "--eps", "-1"], "--eps"),
    "eps with brute": (["render", CORNELL, "--eps", "0.5"], "--eps applies"),
    "eps too small": (["render", CORNELL, "--method", "wspd", "--eps", "1e-300"],
                      "--eps: must lie in [1e-09, 1e+09], got 1e-300"),
    "negative error": (["render", CORNELL, "--method", "lightcuts", "--error", "-0.1"], "--error"),
    "nan error": (["render", CORNELL, "--method", "lightcuts", "--error", "nan"], "--error"),
    "zero max cut": (["render", CORNELL, "--method", "lightcuts", "--max-cut", "0"], "--max-cut"),
    "error with wspd": (["render", CORNELL, "--method", "wspd", "--error", "0.1"], "--error applies"),
    "eps before device and scene": (["render", "nope.toml", "--eps", "0.5", "--device", "no-such"],
                                    "--eps applies to --method wspd or octree-cut, not wspd-tiles"),
    "stats is a folder": (["render", CORNELL, "--stats", "{tmp}/garbage.npz"], "--stats"),
    "vpls to a folder": (["render", CORNELL, "--save-vpls", "{tmp}/folder.npz"], "is a folder"),
    "map to a folder": (["render", CORNELL, "--cluster-map", "{tmp}/folder.png"], "is a folder"),
    "same output twice": (["render", CORNELL, "--cluster-map", "{tmp}/x.png", "-o", "{tmp}/x.png"],
                          "same file"),
    "bad output type": (["render", CORNELL, "-o", "{tmp}/x.jpg"], "unsupported file type"),
    "missing output folder": (["render", CORNELL, "-o", "{tmp}/no/x.png"], "does not exist"),
    "bad stats suffix": (["render", CORNELL, "--stats", "{tmp}/s.txt"], "--stats"),
    "missing vpl file": (["render", CORNELL, "--load-vpls", "{tmp}/none.npz"], "VPL file not found"),
    "garbage vpl file": (["render", CORNELL, "--load-vpls", "{tmp}/garbage.npz"], "not a wspd-cl VPL file"),
}


@pytest.mark.parametrize("case", sorted(BAD_ARGS))
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, case, monkeypatch):
    args, expected = BAD_ARGS[case]
    (tmp_path / "garbage.npz").write_bytes(b"\x00garbage" * 10)
    (tmp_path / "folder.npz").mkdir()
    (tmp_path / "folder.png").mkdir()
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    out = tmp_path / "out.png"
    if "-o" not in args:
        args += ["-o", str(out)]
    monkeypatch.delenv("WSPD_CL_DEVICE", raising=False)
    code = exit_code(args)
    err = capsys.readouterr().err
    assert code == 2
    assert expected in err, err
    assert len(messages(err)) == 1 and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.npz", "folder.png", "garbage.npz"]
    assert not any(list((tmp_path / d).iterdir()) for d in ("folder.npz", "folder.png"))


def test_bad_device_in_environment(tmp_path):
    import os
    env = dict(os.environ, WSPD_CL_DEVICE="no-such-device")
    r = run_cli("render", CORNELL, "-o", str(tmp_path / "x.png"), env=env)
    assert r.returncode == 2 and "no-such-device" in r.stderr and "Traceback" not in r.stderr
    assert len(messages(r.stderr)) == 1
    assert not (tmp_path / "x.png").exists()


def test_devices_with_a_bad_environment_variable_still_lists(monkeypatch, capsys):
    monkeypatch.setenv("WSPD_CL_DEVICE", "no-such-device")
    assert main(["devices"]) == 0
    out = capsys.readouterr()
    assert "0:0" in out.out and "WSPD_CL_DEVICE=no-such-device" in out.err


def test_several_devices_by_spec(monkeypatch):
    from wspd_cl.device.opencl import list_devices, select_devices
    monkeypatch.delenv("WSPD_CL_DEVICE", raising=False)
    every = [d for d in list_devices() if d.usability.usable]
    assert [d.spec for d in select_devices("all")] == [d.spec for d in every]
    assert [d.spec for d in select_devices(every[0].spec)] == [every[0].spec]
    with pytest.raises(UserError, match="named twice"):
        select_devices(f"{every[0].spec},{every[0].spec}")


def test_device_selected_by_environment(monkeypatch, tmp_path):
    from wspd_cl.device.opencl import list_devices, select_device
    first = next(d for d in list_devices() if d.usability.usable)
    monkeypatch.setenv("WSPD_CL_DEVICE", first.spec)
    assert select_device(None).spec == first.spec
    assert select_device(first.spec).spec == first.spec
    pocl = pocl_under_test()
    monkeypatch.setenv("WSPD_CL_DEVICE", "pocl")
    assert select_device(None).spec == pocl.spec


def test_bench_rays_reports_every_set_device_and_embree(capsys):
    """bench-rays on every device by default: one table row per ray set and device, Embree's
    columns with --embree, the answers agreeing; JSON with --json; a bad --sets is refused."""
    assert main(["bench-rays", str(SCENES / "cornell_box.toml"), "--rays", "3000", "--vpls", "64",
                 "--repeat", "1", "--embree", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    from wspd_cl.device.opencl import list_devices
    assert len(r["rows"]) == 3 * sum(d.usability.usable for d in list_devices())
    assert {row["rays"] for row in r["rows"]} == {"renderer", "random", "camera"}
    assert all(row["agreement"] > 0.999 and row["mrays_per_s"] > 0 for row in r["rows"])
    assert r["bvh_sah_cost"] > 1
    pocl_under_test()
    assert main(["bench-rays", str(SCENES / "cornell_box.toml"), "--rays", "3000", "--vpls", "64",
                 "--repeat", "1", "--sets", "camera", "--device", "pocl"]) == 0
    out = capsys.readouterr().out
    assert "| cornell_box | 32 | camera | closest-hit |" in out and "Embree" not in out
    assert "SAH cost" in out
    assert exit_code(["bench-rays", str(SCENES / "cornell_box.toml"), "--sets", "rnd"]) == 2


def test_bench_rays_refuses_a_camera_that_sees_nothing(tmp_path, capsys):
    toml = tmp_path / "s.toml"
    toml.write_text(f"""[camera]
position = [278, 273, -800]
look_at = [278, 273, -1600]
[[mesh]]
file = "{SCENES / 'cornell_box' / 'cornell_box.obj'}"
""")
    assert main(["bench-rays", str(toml), "--rays", "1000", "--repeat", "1"]) == 2
    assert "camera sees no surface" in capsys.readouterr().err


def test_kernels_build_from_a_path_with_spaces(tmp_path, monkeypatch, ctx_factory):
    import shutil
    import wspd_cl.device.opencl as device_module
    from wspd_cl.device.opencl import Programs
    spaced = tmp_path / "with space" / "kernels"
    shutil.copytree(device_module.KERNEL_DIR, spaced)
    monkeypatch.setattr(device_module, "KERNEL_DIR", spaced)
    programs = Programs(ctx_factory())
    assert programs.kernel("brute.cl", "shade_brute") is not None


def test_a_kernel_that_fails_to_build_is_one_line_naming_file_and_device(tmp_path, monkeypatch,
                                                                         ctx_factory, capsys):
    """A compiler error (here: a broken copy of brute.cl) reaches the user as one line naming the
    kernel file, the device and the compiler's first error, through the CLI with exit 2."""
    import shutil
    import wspd_cl.device.opencl as device_module
    from wspd_cl.device.opencl import Programs
    broken = tmp_path / "kernels"
    shutil.copytree(device_module.KERNEL_DIR, broken)
    (broken / "brute.cl").write_text((broken / "brute.cl").read_text()
                                     .replace("uint traced = 0;", "uint traced = undeclared_name;"))
    monkeypatch.setattr(device_module, "KERNEL_DIR", broken)
    ctx = ctx_factory()
    with pytest.raises(UserError, match="kernel build of brute.cl failed on") as exc:
        Programs(ctx).program("brute.cl")
    assert "\n" not in str(exc.value) and ctx.devices[0].name.strip() in str(exc.value)
    assert exit_code(["render", CORNELL, "-o", str(tmp_path / "o.png"), "--resolution", "4x4",
                      "--vpls", "4", "--method", "brute", "-q"]) == 2
    err = capsys.readouterr().err
    assert len(messages(err)) == 1 and "brute.cl" in err and "Traceback" not in err
    assert not (tmp_path / "o.png").exists()


@pytest.mark.parametrize("method", ["wspd", "octree-cut", "lightcuts"])
def test_render_with_clustering_methods(tmp_path, method):
    out, stats, cmap = tmp_path / "w.exr", tmp_path / "s.json", tmp_path / "map.png"
    knob = ["--error", "0.05", "--max-cut", "300"] if method == "lightcuts" else ["--eps", "0.7"]
    assert main(["render", CORNELL, "--method", method, *knob, "-o", str(out), "--vpls",
                 "400", "--resolution", "32x24", "--stats", str(stats), "--cluster-map", str(cmap),
                 "-q"]) == 0
    s = json.loads(stats.read_text())
    assert s["method"] == method
    if method == "lightcuts":
        assert s["error"] == 0.05 and s["max_cut"] == 300
        for key in ("structure_build_s", "light_tree_nodes", "light_tree_bytes",
                    "cut_truncated_pixels"):
            assert key in s
        assert s["light_tree_nodes"] == 2 * 400 - 1 and s["structure_build"] == "device"
    else:
        assert s["eps"] == 0.7
        for key in ("octree_build_s", "octree_nodes", "octree_bytes"):
            assert key in s
    if method == "wspd":
        assert s["wspd_pairs"] > 0 and s["wspd_bytes"] > 0 and "wspd_build_s" in s
    c = s["clusters_per_pixel"]
    assert 1 <= c["mean"] <= c["p95"] <= c["max"] <= 400
    assert read_image(cmap).shape[2] == 3 and np.isfinite(read_image(out)).all()


@pytest.mark.parametrize("options", [[], ["--tile", "4", "--no-shared-visibility"]])
def test_render_with_wspd_tiles_options(tmp_path, options):
    out, stats = tmp_path / "t.exr", tmp_path / "s.json"
    assert main(["render", CORNELL, "-o", str(out), "--vpls", "400", "--resolution", "32x24",
                 "--error", "0.05", *options, "--stats", str(stats), "-q"]) == 0
    s = json.loads(stats.read_text())
    tile = 4 if options else 8
    assert s["method"] == "wspd-tiles" and s["error"] == 0.05 and s["tile"] == tile
    assert s["shared_visibility"] == (not options)
    assert s["tiles"] == -(-32 // tile) * -(-24 // tile) and s["lit_tree_nodes"] == 2 * 400 - 1
    assert s["pixel_tree_nodes"] > 0 and s["pixel_tree_build_s"] > 0      # per launch, in render_s
    assert s["structure_build_s"] > 0 and s["structure_build"] == "device"   # once per VPL set
    assert np.isfinite(read_image(out)).all()


@pytest.mark.parametrize("method", ["lightcuts", "wspd-lit", "wspd-tiles"])
def test_tree_build_numpy_renders_the_same_kind_of_image(tmp_path, method):
    """--tree-build numpy (the host reference) against the default device build: the same
    image up to the trees' float32 rounding and representatives (a few percent here)."""
    images = {}
    for build in ("device", "numpy"):
        out, stats = tmp_path / f"{build}.exr", tmp_path / f"{build}.json"
        assert main(["render", CORNELL, "--method", method, "--tree-build", build, "-o", str(out),
                     "--vpls", "400", "--resolution", "32x24", "--stats", str(stats), "-q"]) == 0
        assert json.loads(stats.read_text())["structure_build"] == build
        images[build] = read_image(out)
    d, h = images["device"], images["numpy"]
    assert np.abs(d - h).mean() <= 0.05 * h.mean()


def test_tree_build_is_checked():
    assert exit_code(["render", CORNELL, "--tree-build", "gpu"]) == 2
    assert exit_code(["render", CORNELL, "--method", "brute", "--tree-build", "numpy"]) == 2


def test_wspd_tiles_options_are_checked():
    assert exit_code(["render", CORNELL, "--tile", "17"]) == 2
    assert exit_code(["render", CORNELL, "--method", "lightcuts", "--tile", "4"]) == 2
    assert exit_code(["render", CORNELL, "--method", "brute", "--no-shared-visibility"]) == 2


def test_bench_build_writes_its_report(tmp_path):
    out = tmp_path / "r.md"
    assert main(["bench-build", CORNELL, "--sizes", "500", "1000", "--eps", "0.5", "1",
                 "--quality-vpls", "200", "--quality-scenes", CORNELL, "--device-quality-vpls",
                 "300", "--device-quality-resolution", "16x12", "--pixel-resolutions", "20x12",
                 "-o", str(out)]) == 0
    data = json.loads(out.with_suffix(".json").read_text())
    assert [(r["vpls"], r["eps"]) for r in data["build"]] == [(500, 0.5), (500, 1.0), (1000, 0.5), (1000, 1.0)]
    assert [r["vpls"] for r in data["trees"]] == [500, 1000]
    assert all(r["light_device_s"] > 0 and r["lit_numpy_s"] > 0 for r in data["trees"])
    quality = data["device_tree_quality"]
    assert [(r["method"], r["build"]) for r in quality] == [
        (m, b) for m in ("lightcuts", "wspd-lit", "wspd-tiles") for b in ("device", "numpy")]
    assert all(r["vpls"] == 300 and r["shadow_rays_per_pixel"] > 0 for r in quality)
    assert [(r["resolution"], r["tiles"]) for r in data["pixel_trees"]] == [("20x12", 6)]
    assert all(r["numpy_s"] > 0 and r["device_kernel_s"] > 0 for r in data["pixel_trees"])
    assert data["light_tree_quality"][-1]["builder"] == "exact greedy"
    assert all(r["rel_rmse"] >= 0 and r["cut_mean"] >= 1 for r in data["light_tree_quality"])
    assert "| cornell_box | 500 | 0.5 |" in out.read_text()


@pytest.mark.parametrize("case", ["nan", "inf", "empty", "negative", "normal"])
def test_bad_vpl_arrays_are_refused(tmp_path, capsys, case):
    n = 0 if case == "empty" else 4
    arrays = {k: np.ones((n, 4), np.float32) for k in ("position", "normal", "intensity")}
    if n:
        arrays["normal"][:] = [0, 1, 0, 0]
        if case in ("nan", "inf"):
            arrays["position"][1, 0] = np.nan if case == "nan" else np.inf
        if case == "negative":
            arrays["intensity"][2, 1] = -1
        if case == "normal":
            arrays["normal"][3] = [0, 2, 0, 0]
    path = tmp_path / "v.npz"
    np.savez(path, **arrays, n_paths=n, seed=0, max_bounces=0)
    out = tmp_path / "o.png"
    assert main(["render", CORNELL, "--method", "wspd", "--load-vpls", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and len(messages(err)) == 1
    expected = {"empty": "no VPL", "negative": "negative", "normal": "unit length"}
    assert expected.get(case, "NaN or infinite") in err
    assert not out.exists()


@pytest.mark.parametrize("spec", ["pocl", "all"])
def test_out_of_resources_at_enqueue_is_one_line_naming_the_device(tmp_path, monkeypatch, capsys,
                                                                   spec):
    """A device that runs out of resources when a shading batch is enqueued (simulated: the
    runtimes here have memory to spare) stops the render with one line naming that device and a
    hint, exit 2, nothing written; with several devices, the device that failed is named."""
    import threading

    import pyopencl as cl
    from wspd_cl.device.opencl import list_devices, select_devices
    from wspd_cl.methods.brute import BruteForce
    if spec == "pocl":
        pocl_under_test()
    failing = select_devices(spec)[-1].device
    real = BruteForce.enqueue
    failed = threading.Event()

    def enqueue(self, inputs, structure, batch, offset, count):
        if inputs.device.context.devices[0] == failing:
            failed.set()
            raise cl.RuntimeError(cl._cl._ErrorRecord("clEnqueueNDRangeKernel failed: "
                                                      "OUT_OF_RESOURCES",
                                                      cl.status_code.OUT_OF_RESOURCES,
                                                      "clEnqueueNDRangeKernel"))
        failed.wait(30)      # the healthy devices leave the failing one a batch to fail on
        return real(self, inputs, structure, batch, offset, count)
    monkeypatch.setattr(BruteForce, "enqueue", enqueue)
    out = tmp_path / "o.png"
    assert exit_code(["render", CORNELL, "-o", str(out), "--resolution", "64x64", "--vpls", "8",
                      "--method", "brute", "--device", spec, "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(messages(err)) == 1 and "Traceback" not in err, err
    assert "OUT_OF_RESOURCES" in err and "smaller --resolution" in err and failed.is_set()
    assert f"on {failing.name.strip()} ({failing.platform.name.strip()})" in err
    others = [d for d in list_devices() if d.device != failing]
    assert spec == "pocl" or all(f"on {d.name} (" not in err for d in others)
    assert not out.exists()


@pytest.mark.parametrize("case, cause", [
    ("camera_inside", "is inside a closed mesh that holds no emitter"),
    ("sealed_light", "every emitter is sealed inside a closed mesh"),
    ("light_facing_void", "every emitter (2 triangles) faces away from the scene")])
def test_a_black_render_names_its_cause(tmp_path, capsys, case, cause):
    out = tmp_path / "black.png"
    assert exit_code(["render", str(SCENES / "stress" / f"{case}.toml"), "-o", str(out),
                      "--resolution", "12x12", "--vpls", "64", "-q"]) == 0
    warning = [ln for ln in capsys.readouterr().err.splitlines() if "the image is black" in ln]
    assert len(warning) == 1 and cause in warning[0] and out.is_file()


def test_a_nearly_black_render_warns_and_a_lit_one_does_not(tmp_path, capsys):
    """Below 0.5 % lit pixels an image is nearly black (the warning counts them); the Cornell
    box's geometry shows no cause, so the warning says where else to look."""
    from wspd_cl.cli import _black_image_warning
    from wspd_cl.scene.loader import load_scene
    scene = load_scene(SCENES / "cornell_box.toml")
    image = np.zeros((100, 100, 3), np.float32)
    assert "the image is black: the camera sees no lit surface" in _black_image_warning("x", scene, image)
    image[0, :4] = 1.0
    assert "nearly black (4 of 10000 pixels lit)" in _black_image_warning("x", scene, image)
    image[1] = 1.0
    assert _black_image_warning("x", scene, image) is None
    assert exit_code(["render", str(SCENES / "cornell_box.toml"), "-o", str(tmp_path / "c.png"),
                      "--resolution", "12x12", "--vpls", "64", "-q"]) == 0
    assert "black" not in capsys.readouterr().err

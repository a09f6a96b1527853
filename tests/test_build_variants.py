"""The build variants' one table (device/variants.py): each flag is a -D option a kernel reads,
a device's twins share its context and queue and are made once, and the variant a scene's
buffers need travels with them (PackedScene.variant; DeviceScene.device), composed with the device's own."""
import re
from pathlib import Path

from conftest import SCENES
from wspd_cl.device.kernel_sources import include_closure
from wspd_cl.device.opencl import KERNEL_DIR
from wspd_cl.tracing.packed_scene import PackedScene, upload_scene
from wspd_cl.device.variants import VARIANT_FLAGS, BuildVariant
from wspd_cl.scene.loader import load_scene
from wspd_cl.structures.bvh import build_bvh


def test_every_flag_is_read_by_a_kernel_and_every_kernel_flag_is_in_the_table():
    sources = "".join(p.read_text() for cl_file in KERNEL_DIR.glob("*.cl")
                      for p in include_closure([cl_file.name]))
    read = set(re.findall(r"#\s*(?:ifdef|ifndef|if defined\(?)\s*\(?(WSPD_CL_[A-Z_]+)", sources))
    table = {option.removeprefix("-D") for option, _, _ in VARIANT_FLAGS.values()}
    assert table == read


def test_options_follow_the_flags():
    assert BuildVariant().options() == ()
    assert BuildVariant(cutouts=True, skip_shadow_rays=True).options() == (
        "-DWSPD_CL_CUTOUTS", "-DWSPD_CL_SKIP_SHADOW_RAYS")


def test_twins_share_the_context_and_queue_and_are_made_once(dev):
    bare = dev.with_variant(skip_shadow_rays=True)
    assert bare is not dev and bare.context is dev.context and bare.queue is dev.queue
    assert dev.with_variant(skip_shadow_rays=True) is bare
    assert bare.with_variant(skip_shadow_rays=False) is dev and dev.with_variant() is dev
    assert "-DWSPD_CL_SKIP_SHADOW_RAYS" in bare.programs.options
    assert "-DWSPD_CL_SKIP_SHADOW_RAYS" not in dev.programs.options


def test_a_scene_carries_the_variant_its_buffers_need(dev):
    """The packed scene knows the build its arrays need; on a device it holds that twin,
    composed with the device's own flags, so that no caller picks one."""
    scene = load_scene(SCENES / "stress" / "specular_cutout.toml")      # a cut-out
    bvh = build_bvh(scene.triangles)
    packed = PackedScene.pack(scene, bvh)
    assert packed.variant_flags == {"cutouts": True}
    assert packed.to_device(dev).device.variant == BuildVariant(cutouts=True)
    # composed with the device's own flags: the bench's no-shadow-ray runs of a cut-out scene
    bare = dev.with_variant(skip_shadow_rays=True)
    assert packed.to_device(bare).device.variant == BuildVariant(cutouts=True,
                                                                 skip_shadow_rays=True)
    plain = load_scene(SCENES / "cornell_box.toml")
    assert PackedScene.pack(plain, build_bvh(plain.triangles)).variant_flags == {"cutouts": False}
    assert upload_scene(bare, plain, build_bvh(plain.triangles)).device is bare
    # a plain scene on a cut-out twin is read by the plain build
    cut = packed.to_device(dev).device
    assert upload_scene(cut, plain, build_bvh(plain.triangles)).device is dev


def test_no_caller_outside_the_device_layer_picks_the_scenes_variant():
    """The build a scene's arrays need is picked in the device layer only, from the arrays'
    variant (Device.upload_for_variant): outside wspd_cl/device, Device.with_variant is called
    only for the bench's measurement builds (shadow rays or slc's descent skipped, chosen once
    per run), and no module names the scene's flag but the packer."""
    import wspd_cl
    package = Path(wspd_cl.__file__).parent
    measuring = {"skip_shadow_rays", "slc_skip_descent"}
    for path in package.rglob("*.py"):
        if path.parent.name == "device":
            continue
        text = path.read_text()
        for call in re.findall(r"with_variant\(([^)]*)\)", text):
            flags = set(re.findall(r"(\w+)\s*=", call))
            assert flags and flags <= measuring, (path, call)
        if path.name != "packed_scene.py":
            assert not re.search(r"cutouts\s*=\s*(True|False)|[\"']cutouts[\"']", text), path
        assert not re.search(r"\b(device_for|device_for_scene|variant_of)\b", text), path

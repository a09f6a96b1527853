"""The build variants' one table (device/variants.py): each flag is a -D option a kernel reads,
a device's twins share its context and queue and are made once, and the variant a scene's
buffers need travels with them (DeviceScene.device_for), composed with the device's own."""
import re

from conftest import SCENES
from wspd_cl.device.kernel_sources import include_closure
from wspd_cl.device.opencl import KERNEL_DIR
from wspd_cl.tracing.packed_scene import DeviceScene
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
    scene = load_scene(SCENES / "stress" / "specular_cutout.toml")      # a cut-out
    bvh = build_bvh(scene.triangles)
    dscene = DeviceScene.upload(dev, scene, bvh)
    assert dscene.cutouts and DeviceScene.variant_of(scene) == {"cutouts": True}
    assert dscene.device_for(dev).variant == BuildVariant(cutouts=True)
    # composed with the device's own flags: the bench's no-shadow-ray runs of a cut-out scene
    bare = dev.with_variant(skip_shadow_rays=True)
    assert dscene.device_for(bare).variant == BuildVariant(cutouts=True, skip_shadow_rays=True)
    plain = load_scene(SCENES / "cornell_box.toml")
    assert DeviceScene.device_for_scene(bare, plain) is bare
    assert DeviceScene.upload(bare, plain, build_bvh(plain.triangles)).device_for(bare) is bare

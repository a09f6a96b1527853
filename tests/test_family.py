"""The generated scene family (scenes/family/make_family.py; issue 40): the committed files are
what the generator writes, every scene loads with lights the camera's rays meet surfaces under,
and every feature of the family appears in it."""
import sys
from collections import Counter
from pathlib import Path

import numpy as np
from conftest import SCENES
from wspd_cl.scene.loader import load_scene
from wspd_cl.base.settings import RenderSettings

FAMILY = SCENES / "family"
sys.path.insert(0, str(FAMILY))
import make_family  # noqa: E402


def test_the_committed_family_is_what_the_generator_writes(tmp_path):
    make_family.main(tmp_path)
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    committed = sorted(p.relative_to(FAMILY) for p in FAMILY.rglob("*")
                       if p.is_file() and p.suffix in (".toml", ".obj", ".mtl"))
    assert written == committed
    for rel in written:
        assert (tmp_path / rel).read_bytes() == (FAMILY / rel).read_bytes(), rel


def test_every_feature_appears_four_times():
    counts = Counter(make_family.FEATURES[k % len(make_family.FEATURES)]
                     for k in range(make_family.COUNT))
    assert make_family.COUNT == 20 and set(counts.values()) == {4}
    scales = [make_family.family_scene(k)[4] for k in range(make_family.COUNT)]
    assert min(scales) < 0.1 and max(scales) > 10          # scale spans the range


def test_every_family_scene_loads_lit_and_in_view(dev):
    from wspd_cl.tracing.gbuffer import primary_gbuffer
    from wspd_cl.tracing.packed_scene import upload_scene
    from wspd_cl.structures.bvh import build_bvh
    for k in range(make_family.COUNT):
        scene = load_scene(FAMILY / f"family_{k:02d}.toml")
        assert scene.emitter_mask.any(), k
        points = scene.triangles.reshape(-1, 3)
        eye = np.asarray(scene.camera.position)
        assert ((eye > points.min(axis=0)) & (eye < points.max(axis=0))).all(), k
        dscene = upload_scene(dev, scene, build_bvh(scene.triangles))
        assert primary_gbuffer(dscene, RenderSettings(resolution=(16, 16))).hit.mean() > 0.5, k

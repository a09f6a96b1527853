"""`wspd-cl compare` and the metrics, against values computed here by hand."""
import json

import numpy as np
import pytest

from conftest import messages
from wspd_cl.cli import main
from wspd_cl.images.files import read_image, write_image
from wspd_cl.images.metrics import compare_images


def test_metrics_by_hand():
    ref = np.ones((4, 5, 3), np.float32)
    ref[0, 0] = 3.0
    test = ref.copy()
    test[1, 1] = 1.5                    # one pixel off by 0.5 in every channel
    m = compare_images(ref, test, floor=1e-3)
    diff = np.zeros_like(ref); diff[1, 1] = 0.5
    assert m["relative_rmse"] == pytest.approx(np.sqrt((diff ** 2).sum() / (ref ** 2).sum()))
    rel = 0.5 / (1.0 + 1e-3 * 3.0)
    assert m["relative_error"]["max"] == pytest.approx(rel)
    assert m["relative_error"]["mean"] == pytest.approx(rel / 20)
    assert m["psnr_db"] == pytest.approx(10 * np.log10(9.0 / (0.25 * 3 / 60)))
    same = compare_images(ref, ref)
    assert same["relative_rmse"] == 0 and same["psnr_db"] is None and same["relative_error"]["max"] == 0


def test_compare_cli(tmp_path, capsys):
    rng = np.random.default_rng(0)
    ref = rng.random((16, 12, 3)).astype(np.float32) + 0.1
    test = ref * 1.01
    write_image(tmp_path / "r.exr", ref)
    write_image(tmp_path / "t.exr", test)
    heat = tmp_path / "h.png"
    assert main(["compare", str(tmp_path / "r.exr"), str(tmp_path / "t.exr"), "--json",
                 "--heatmap", str(heat)]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["relative_rmse"] == pytest.approx(0.01, rel=1e-5)
    assert m["relative_error"]["p99"] == pytest.approx(0.01, rel=0.01)
    assert read_image(heat).shape[2] == 3
    for key in ("flip", "ssim", "psnr_db"):
        assert key in m
    assert main(["compare", str(tmp_path / "r.exr"), str(tmp_path / "t.exr")]) == 0
    assert "relative RMSE 0.01000" in capsys.readouterr().out


def test_compare_refuses_bad_input(tmp_path, capsys):
    write_image(tmp_path / "r.exr", np.ones((4, 4, 3), np.float32))
    write_image(tmp_path / "s.exr", np.ones((5, 4, 3), np.float32))
    write_image(tmp_path / "z.exr", np.zeros((4, 4, 3), np.float32))
    cases = [(["r.exr", "s.exr"], "differs"), (["r.exr", "none.exr"], "not found"),
             (["z.exr", "r.exr"], "reference is black"),
             (["r.exr", "r.exr", "--heatmap", "x.jpg"], "--heatmap")]
    for args, expected in cases:
        paths = [str(tmp_path / a) if a.endswith((".exr", ".jpg")) else a for a in args]
        assert main(["compare", *paths]) == 2
        err = capsys.readouterr().err
        assert expected in err and len(messages(err)) == 1
    assert not (tmp_path / "x.jpg").exists()


def test_flip_and_ssim_from_the_metrics_extra():
    """The README's test command installs the `metrics` extra: FLIP and SSIM are computed, 0 and
    1 for identical images, and SSIM is left out of images smaller than its 3x3 window."""
    rng = np.random.default_rng(1)
    ref = rng.random((16, 12, 3)).astype(np.float32) + 0.1
    same = compare_images(ref, ref)
    assert same["flip"] == pytest.approx(0, abs=1e-6) and same["ssim"] == pytest.approx(1)
    worse = compare_images(ref, ref * rng.uniform(0.5, 1.5, ref.shape).astype(np.float32))
    assert 0 < worse["flip"] <= 1 and worse["ssim"] < same["ssim"]
    for shape in ((4, 5, 3), (2, 9, 3)):
        small = rng.random(shape).astype(np.float32) + 0.1
        m = compare_images(small, small * 1.1)
        assert (m["ssim"] is None) == (min(shape[:2]) < 3)
    black = compare_images(np.zeros_like(ref), np.zeros_like(ref))
    assert black["relative_rmse"] == 0 and black["flip"] is None and black["psnr_db"] is None
